// Layout: the static world of an episode, compiled once from a layout file and shared read-only.
//
// A layout file (JSON, layouts/*.json; format in docs/layouts.md) gives walls as boxes or polygons in a
// world of given size, the robot's routes (start area -> goal area), the pedestrians' start and end areas and
// a default pedestrian count. Compilation adds the world's border, orients every polygon counter-clockwise,
// lists the wall edges (for lidar and ORCA) and rasterises an occupancy grid with a clearance map (for
// sampling, planning and pedestrian routing). Loader errors name the file, the field and the reason.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/rng.h"
#include "core/base/status.h"
#include "core/geom/geom.h"

namespace socnav::layout {

using geom::Vec2;

struct Area {
  Vec2 centre = Vec2::Zero();  // m
  double radius = 0.0;         // m, > 0
};

struct Route {
  Area start, goal;
};

// floor(d / resolution), the Grid's cell formula, from a product with inv_resolution = 1 / resolution for
// callers in a hot loop: the two quotients differ by a few units in the last place, so the product's floor is
// the quotient's except within 1e-9 cells of an integer (far above the products' rounding for |d| < 1e5
// cells), where the division decides.
inline int FloorCells(double d, double resolution, double inv_resolution) {
  constexpr double kCellEps = 1e-9;
  const double q = d * inv_resolution;
  const double f = std::floor(q);
  if (q - f > kCellEps && f + 1.0 - q > kCellEps) return static_cast<int>(f);
  return static_cast<int>(std::floor(d / resolution));
}

// Occupancy grid with a clearance map. Cell (ix, iy) covers [origin + (ix, iy) * resolution, + resolution).
struct Grid {
  double resolution = 0.05;  // m per cell
  Vec2 origin = Vec2::Zero();
  int width = 0, height = 0;
  std::vector<uint8_t> occupied;  // 1 where the cell centre is inside an obstacle or outside the world
  std::vector<float> clearance;   // m from the cell centre to the nearest occupied cell (0 when occupied)

  bool InBounds(int ix, int iy) const { return ix >= 0 && iy >= 0 && ix < width && iy < height; }
  int Index(int ix, int iy) const { return iy * width + ix; }
  int CellX(double x) const { return static_cast<int>(std::floor((x - origin.x()) / resolution)); }
  int CellY(double y) const { return static_cast<int>(std::floor((y - origin.y()) / resolution)); }
  Vec2 CellCentre(int ix, int iy) const;
  // Clearance at the cell holding p (0 outside the grid).
  double ClearanceAt(const Vec2& p) const;
};

// CrowdNav's circle crossing (its crowd_sim.generate_circle_crossing_human): each pedestrian starts at a
// uniformly random angle on the circle, displaced by uniform noise in [-noise, noise] m on each axis, at
// least radius_i + radius_j + discomfort from every agent placed before it and from their goals (the
// robot's start and goal included); its goal is the point reflection of its start through the centre; it
// walks straight to it, slowing over its last metre, and stays there (no new goal).
struct CircleCrossing {
  bool enabled = false;
  Vec2 centre = Vec2::Zero();
  double radius = 4.0;       // m (CrowdNav's circle_radius)
  double noise = 0.5;        // m (CrowdNav: (rand - 0.5) * v_pref with v_pref = 1 m/s)
  double discomfort = 0.2;   // m (CrowdNav's discomfort_dist)
};

struct Layout {
  std::string name;         // e.g. "WALLS-H"
  std::string description;
  std::string source;       // the file it was loaded from
  bool test = false;        // a test layout (never trained on in the paper)
  Vec2 world_min = Vec2::Zero(), world_max = Vec2::Zero();
  std::vector<geom::Polygon> obstacles;  // as written, counter-clockwise, the world border included
  // The boundary between solid and free space: boxes merged (no hidden or shared edges), each loop with the
  // solid on the left of every edge (so loops around free space run clockwise). Polygons written as such
  // keep their own outline. Lidar, ORCA and the contact world use these.
  std::vector<geom::Polygon> outlines;
  std::vector<geom::Segment> segments;   // every outline edge; the free side is on the right
  std::vector<Route> robot_routes;
  bool routes_reversible = true;         // a route may be driven goal -> start too
  std::vector<Area> pedestrian_starts, pedestrian_ends;
  // "pedestrians": {"paired": true}: a pedestrian spawned in starts[i] walks to ends[i] and back, for good
  // (CrowdNav's circle crossing); otherwise each goal is a random end area.
  bool pedestrians_paired = false;
  // "pedestrians": {"circle": {...}}: CrowdNav's circle crossing decides starts and goals (the start and end
  // areas then only draw the circle and bound the count).
  CircleCrossing pedestrian_circle;
  int default_pedestrians = 0;
  int max_pedestrians = 0;
  Grid grid;
  // obstacles[k]'s bounding box, made with the grid (RasteriseObstacles). Clearance tests whether p lies
  // inside an obstacle only where p is within its box; empty (every obstacle tested) until made.
  struct Bounds {
    Vec2 lo, hi;
  };
  std::vector<Bounds> obstacle_bounds;

  // Exact distance from p to the nearest wall edge; negative when p is inside an obstacle.
  double Clearance(const Vec2& p) const;
  // Clearance(p) >= clearance, for clearance > 0, without the distance to every edge: it stops at the first
  // edge nearer than that and skips edges whose box lies farther.
  bool ClearOf(const Vec2& p, double clearance) const;
  // Whether p lies inside one of `obstacles` (testing only those whose box may hold it).
  bool InsideAnObstacle(const Vec2& p) const;
};

// Draws a point uniformly in `area` that lies in the world with at least `clearance` m to every wall (200
// tries); false when none was found.
bool SampleInArea(const Layout& layout, const Area& area, double clearance, Rng& rng, Vec2* out);

// Parses and compiles a layout document. `source` names it in errors ("layouts/WALLS-A.json").
// `base_dir` resolves relative paths (map files).
Result<std::shared_ptr<const Layout>> ParseLayout(const nlohmann::json& doc, const std::string& source,
                                                  const std::string& base_dir = ".");
Result<std::shared_ptr<const Layout>> LoadLayoutFile(const std::string& path);

// The folder of shipped layouts: $SOCNAV_LAYOUTS, else $SOCNAV_ROOT/layouts, else the source tree's.
std::string LayoutDir();
// Names of the shipped layouts (files LayoutDir()/NAME.json), sorted.
std::vector<std::string> LayoutNames();
// A shipped layout by name, or a generated one ("PROC-<seed>", "FLAT-<seed>", "ROOMS-<seed>": procedural.h); compiled once
// per process and shared (thread-safe).
Result<std::shared_ptr<const Layout>> LoadNamed(const std::string& name);

// Training sets of the paper: T1 = WALLS-A+B+F, T2 = A+B+D, T3 = A+D+F, T4 = A+D+E; procedural ones: PROC =
// PROC-1 .. PROC-100 (kProcTrainCount, procedural.h), T1+PROC = T1's three then PROC's hundred, FLAT =
// FLAT-1 .. FLAT-100 (apartments), T1+PROC+FLAT = T1+PROC then FLAT's hundred, ROOMS = ROOMS-1 .. ROOMS-100
// (apartments of rooms opening into each other), T1+PROC+FLAT+ROOMS = T1+PROC+FLAT then ROOMS's hundred (an
// episode draws uniformly from the list). Empty for other names.
std::vector<std::string> TrainingSet(const std::string& name);
// The names TrainingSet knows, in the order above.
const std::vector<std::string>& TrainingSetNames();

// Geometry for drawing (GET /v1/layouts/{name}, docs/api.md).
nlohmann::json ToDrawingJson(const Layout& layout);

}  // namespace socnav::layout
