// SVG pictures of a layout, optionally with one episode drawn over it (docs/layouts/*.svg, episode replays).
//
// The picture is a standalone SVG document in world coordinates scaled to pixels (y up in the world, so the
// picture is flipped). It draws the walls (the world's border boxes clipped to the world), a 1 m grid with a
// scale bar, each robot route's start (green) and goal (red) area with an arrow start -> goal (double-headed
// when the routes are reversible), the pedestrians' start (blue) and end (light blue) areas, and the name.
// With an overlay, the areas fade, the route arrows are left out and the episode is drawn on top.
// Pure function of its inputs; thread-safe.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/geom/geom.h"
#include "core/layout/layout.h"

namespace socnav::layout {

// One episode drawn over the layout. Every field is optional: empty vectors and strings are not drawn.
struct SvgOverlay {
  std::vector<geom::Vec2> robot_trajectory;                    // m, robot centre per step, in order
  std::vector<geom::Vec2> planned_path;                        // m, the global planner's waypoints
  std::vector<std::vector<geom::Vec2>> pedestrian_trajectories;  // m, one polyline per pedestrian
  std::optional<geom::Vec2> episode_start, episode_goal;       // m, the sampled start and goal
  std::optional<geom::Vec2> robot_final;                       // m, robot centre at the episode's end
  double robot_radius = 0.18;                                  // m, > 0
  std::vector<geom::Vec2> pedestrians_final;                   // m, pedestrian centres at the episode's end
  double pedestrian_radius = 0.3;                              // m, > 0
  double goal_tolerance = 0.5;                                 // m, radius drawn around episode_goal
  std::string caption;                                         // e.g. "success in 212 steps"
};

// The layout as an SVG document (UTF-8 text). `overlay` may be null.
std::string RenderLayoutSvg(const Layout& layout, const SvgOverlay* overlay = nullptr);

}  // namespace socnav::layout
