// Pieces of layout compilation shared between the layout file and map loaders.
#pragma once

#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/rng.h"
#include "core/base/status.h"
#include "core/layout/layout.h"

namespace socnav::layout {

// Fills grid.clearance from grid.occupied (exact Euclidean distance transform).
void ComputeClearance(Grid& grid);

// Rasterises `layout.obstacles` into layout.grid at `resolution`, computes clearance and the obstacles' bounding
// boxes (layout.obstacle_bounds).
void RasteriseObstacles(Layout& layout, double resolution);

// Fills `layout.outlines` from `boxes` (merged) and `polygons` (kept), then `layout.segments`.
void BuildOutlines(Layout& layout, const std::vector<geom::Polygon>& boxes, const std::vector<geom::Polygon>& polygons);

// Geodesic distances (m) from `from` over cells with clearance >= `clearance`, 8-connected; +inf where unreached.
std::vector<float> GeodesicDistances(const Grid& g, const Vec2& from, double clearance);

// A candidate place for an area: robot areas go only where `robot` is set, pedestrian areas anywhere.
struct AreaPlace {
  Vec2 p;
  bool robot = false;
};
struct AreaRules {
  int routes = 3;
  double route_length_min = 8, route_length_max = 24;  // m, path length at 0.25 m clearance
  int pedestrians = 3, max_pedestrians = 6;
};

// Areas at candidate places on `g`: keeps places with room for a pedestrian area (clearance >= 0.45 m) in the
// region reachable at a pedestrian's clearance from the most open place; robot routes are random pairs of
// robot places with a path length in range, each place in one route while others remain; pedestrian starts
// are places 0.48 m (rim to rim) clear of every robot area, ends every place. Radii leave room for the agent
// (robot clearance - 0.28 m in [0.1, 0.5], pedestrian clearance - 0.4 m in [0.05, 0.7]). Returns
// {"robot": {"routes": ...}, "pedestrians": {...}} of a layout document, or why no such areas exist.
Result<nlohmann::json> PlaceAreas(const Grid& g, const std::vector<AreaPlace>& candidates, const AreaRules& rules,
                                  Rng& rng);

// Every robot area is reachable from pedestrians.starts[0] at the robot's clearance (one world, not two).
Status CheckRobotReachesPedestrians(const Layout& layout);

}  // namespace socnav::layout
