// Global planners behind one interface, and grid search utilities shared with pedestrians and baselines.
//
// A planner finds a collision-free path for a disc of given clearance through a Layout's free space. The path
// is planned once per episode, shortened by line-of-sight shortcuts, and resampled into waypoints.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/geom/geom.h"
#include "core/layout/layout.h"

namespace socnav::plan {

using geom::Vec2;

// Every way planning can fail has its own name (Nav2-style).
enum class PlanError { kNone, kStartOccupied, kGoalOccupied, kNoPath, kTimeout };
const char* PlanErrorName(PlanError e);  // "start_occupied", ...

struct PlanResult {
  PlanError error = PlanError::kNone;
  std::vector<Vec2> path;  // start first, goal last; empty on failure
  bool ok() const { return error == PlanError::kNone; }
};

class GlobalPlanner {
 public:
  virtual ~GlobalPlanner() = default;
  // Plans from start to goal keeping at least the planner's clearance from walls. `seed` drives any randomness:
  // same inputs and seed -> same path. Not thread-safe; use one planner per environment.
  virtual PlanResult Plan(const Vec2& start, const Vec2& goal, uint64_t seed) = 0;
};

// Which implementation runs RRT-Connect. Both give the same path and the same error for the same inputs and
// seed (plan_test's equivalence test, every shipped layout and both env clearances).
enum class RrtPath {
  // socnav's own RRT-Connect: OMPL 1.5's RRTConnect::solve step for step (the same sampler draws, tree
  // growth, connection attempts and budget checks) on flat arrays, without OMPL's per-state allocations,
  // virtual calls and bookkeeping. The default.
  kOwn,
  // OMPL's stock set-up: its RRTConnect with its GNAT nearest-neighbour structure, a std::function validity
  // checker and its DiscreteMotionValidator, and the reference line-of-sight test in the shortcut pass (the
  // original path; kept for tests and bench_reset's side-by-side figures).
  kReference,
};
const char* RrtPathName(RrtPath path);  // "own", "reference"

// RRT-Connect over the plane (states valid where the clearance grid allows `clearance`; OMPL 1.5's algorithm
// and parameters: range 0.2 of the world's diagonal, motions checked every half grid cell), with our own
// seeded sampler and a budget of `iterations` instead of a wall-clock one, so that it is deterministic; past
// the budget the plan fails with kTimeout. Start and goal in different components of the clear cells fail
// with kNoPath at once on kOwn (RRT-Connect could not join them; kReference spends its budget and says
// kTimeout).
std::unique_ptr<GlobalPlanner> MakeOmplPlanner(std::shared_ptr<const layout::Layout> layout, double clearance,
                                               int iterations = 20000, RrtPath path = RrtPath::kOwn);

// A* on the clearance grid (8-connected), optimal on the grid.
std::unique_ptr<GlobalPlanner> MakeGridPlanner(std::shared_ptr<const layout::Layout> layout, double clearance);
// "ompl" or "grid"; nullptr for other names. `iterations` and `path`: the RRT-Connect planner's.
std::unique_ptr<GlobalPlanner> MakePlanner(const std::string& name, std::shared_ptr<const layout::Layout> layout,
                                           double clearance, int iterations = 20000, RrtPath path = RrtPath::kOwn);

// Whether the straight segment a-b keeps `clearance` everywhere (sampled every grid cell).
bool SegmentClear(const layout::Grid& grid, const Vec2& a, const Vec2& b, double clearance);
// The same verdict, every sample tested (the original implementation, for the reference path and tests).
bool SegmentClearReference(const layout::Grid& grid, const Vec2& a, const Vec2& b, double clearance);

// Greedy line-of-sight shortcutting: from each kept point, jump to the farthest later point in sight.
// `reference`: through SegmentClearReference (the same path).
std::vector<Vec2> Shortcut(const layout::Grid& grid, const std::vector<Vec2>& path, double clearance,
                           bool reference = false);

// Moves a path planned at clearance `tight` away from walls, towards `preferred`, where the free space allows
// (for a path that had to fall back to `tight` for one narrow door: the rest of it then hugs every corner).
// The path is densified every 0.1 m; each inner point climbs the clearance grid's gradient in steps of at
// most one cell until it keeps `preferred`, reaches a ridge (the middle of a passage: the clearance stops
// growing) or has moved `preferred` - `tight`. A point whose leg to its neighbour would lose `tight` goes
// back to where it was. Ends stay put. Deterministic: a function of the grid and the path.
std::vector<Vec2> WidenPath(const layout::Grid& grid, const std::vector<Vec2>& path, double tight, double preferred);

// Geodesic distance (m) from every cell to the nearest seed cell, through cells with clearance >= `clearance`
// (8-connected Dijkstra). Unreachable cells hold +infinity.
std::vector<float> DistanceField(const layout::Grid& grid, const std::vector<int>& seed_cells, double clearance);

// Cells whose centre lies inside the disc.
std::vector<int> CellsInDisc(const layout::Grid& grid, const Vec2& centre, double radius);

}  // namespace socnav::plan
