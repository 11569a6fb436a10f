// Layered costmap in the manner of ROS costmap_2d: a static layer from the layout's occupancy grid, an
// obstacle layer marked (and ray-trace cleared) from the lidar, and an inflation layer over both.
//
// Costs are costmap_2d's: 254 lethal (an occupied cell), 253 inscribed (a robot centre there touches an
// obstacle), 252 * exp(-cost_scaling_factor * (d - inscribed_radius)) from the inscribed radius to the
// inflation radius, 0 beyond; d is the distance (m) between cell centres.
//
// Cost: the static layer is inflated once per layout (from Grid::clearance). Obstacle marks are inflated
// only inside the rolling local window (local_size x local_size m round the robot, like a rolling local
// costmap); outside it a cell has its static cost. A Costmap is one robot's: not thread-safe.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "core/geom/geom.h"
#include "core/layout/layout.h"

namespace socnav::baselines {

inline constexpr uint8_t kLethalCost = 254;
inline constexpr uint8_t kInscribedCost = 253;
inline constexpr uint8_t kFreeCost = 0;

struct CostmapParams {
  double robot_radius = 0.18;         // m, > 0 (the env's robot)
  double footprint_padding = 0.05;    // m, >= 0: the inscribed radius is robot_radius + padding
  double inflation_radius = 2.50;     // m, > inscribed radius
  double cost_scaling_factor = 2.58;  // 1/m, > 0
  double obstacle_range = 2.5;        // m: lidar hits nearer than this are marked (costmap_2d default)
  double raytrace_range = 3.0;        // m: cells along a beam up to this range are cleared
  double local_size = 6.0;            // m: side of the rolling window with the obstacle layer inflated

  double inscribed_radius() const { return robot_radius + footprint_padding; }
};

// costmap_2d's InflationLayer::computeCost for a cell `d` m from the nearest lethal cell.
uint8_t InflationCost(double d, const CostmapParams& p);

class Costmap {
 public:
  // `layout` must outlive the costmap. Builds the inflated static layer (O(cells)).
  Costmap(const layout::Layout& layout, const CostmapParams& params);

  // Forgets every obstacle mark (a new episode).
  void ClearObstacles();
  // Ray-traces each beam from `pose`: cells it passes are cleared, its end cell is marked when the range is
  // below both range_max and obstacle_range. Beam i points at heading - fov/2 + i * fov / (n - 1).
  void UpdateFromScan(const geom::Vec2& position, double heading, const std::vector<float>& ranges, double fov,
                      double range_max);
  // The original implementation of UpdateFromScan: every sample of every beam (the same marks; kept for
  // benchmarks and the equivalence tests).
  void UpdateFromScanReference(const geom::Vec2& position, double heading, const std::vector<float>& ranges,
                               double fov, double range_max);
  // Re-centres the local window on `centre` and inflates the obstacle marks inside it.
  void UpdateWindow(const geom::Vec2& centre);
  // The original implementation of UpdateWindow: the same window costs, computed without the tables
  // (kept for benchmarks and the equivalence test).
  void UpdateWindowReference(const geom::Vec2& centre);

  // Cost of cell (ix, iy): window costs inside the window, static costs elsewhere; lethal off the map.
  uint8_t Cost(int ix, int iy) const;
  uint8_t CostAt(const geom::Vec2& p) const { return Cost(grid_.CellX(p.x()), grid_.CellY(p.y())); }
  // Cost() for callers in a hot loop: the same value, computed inline (CellX/CellY are the Grid's formulae).
  int CellXOf(double x) const { return FloorCells(x - grid_.origin.x()); }
  int CellYOf(double y) const { return FloorCells(y - grid_.origin.y()); }
  int FloorCells(double d) const { return layout::FloorCells(d, grid_.resolution, inv_resolution_); }
  uint8_t FastCost(int ix, int iy) const {
    if (ix < 0 || iy < 0 || ix >= grid_.width || iy >= grid_.height) return kLethalCost;
    const unsigned wx = static_cast<unsigned>(ix - wx0_), wy = static_cast<unsigned>(iy - wy0_);
    if (wx < static_cast<unsigned>(wn_) && wy < static_cast<unsigned>(wn_)) return window_cost_[wy * wn_ + wx];
    return static_cost_[static_cast<size_t>(iy) * grid_.width + ix];
  }
  uint8_t FastCostAt(const geom::Vec2& p) const { return FastCost(CellXOf(p.x()), CellYOf(p.y())); }
  // Raw layers: static costs per map cell (row-major), window costs per window cell (row-major, lethal
  // where the window leaves the map).
  const std::vector<uint8_t>& static_costs() const { return static_cost_; }
  const std::vector<uint8_t>& window_costs() const { return window_cost_; }
  // Per map cell, the lowest cost Cost() can give it for any window and marks: the smaller of its static
  // cost and its window cost without marks (the window's table rounds distances to 5 mm, so the two differ
  // by a unit here and there). GuidedDijkstra's landmark field is computed on these.
  const std::vector<uint8_t>& floor_costs() const { return floor_cost_; }
  uint8_t StaticCost(int ix, int iy) const;
  bool Marked(int ix, int iy) const;

  const layout::Grid& grid() const { return grid_; }
  const CostmapParams& params() const { return params_; }
  // The window: cells [x0, x0 + size) x [y0, y0 + size).
  int window_x0() const { return wx0_; }
  int window_y0() const { return wy0_; }
  int window_size() const { return wn_; }
  bool InWindow(int ix, int iy) const { return ix >= wx0_ && iy >= wy0_ && ix < wx0_ + wn_ && iy < wy0_ + wn_; }

 private:
  const layout::Grid& grid_;
  CostmapParams params_;
  double inv_resolution_;
  std::vector<uint8_t> static_cost_;
  std::vector<uint8_t> marks_;       // per map cell
  std::vector<int> mark_list_;       // indices with marks_ set (may hold stale entries; compacted lazily)
  // Marks per block of kBlockCells x kBlockCells map cells (bw_ blocks a row), kept by UpdateFromScan only:
  // UpdateFromScanReference leaves them stale, so a costmap uses one of the two.
  static constexpr int kBlockShift = 3, kBlockCells = 1 << kBlockShift;
  static constexpr double kSkipMargin = 1e-6;  // m
  std::vector<uint16_t> block_marks_;
  int bw_ = 0;
  std::vector<double> ray_t_;        // UpdateFromScan's sample distances along a beam
  std::vector<geom::Vec2> beam_dir_;  // UpdateFromScan's scratch: each beam's direction
  std::vector<uint8_t> lut_;         // cost by squared distance in cells, up to the inflation radius
  int wx0_ = 0, wy0_ = 0, wn_ = 0;
  std::vector<uint8_t> window_cost_;
  std::vector<float> edt_, tmp_;     // scratch for the distance transform
  std::vector<int> v_;
  std::vector<float> z_;
  std::vector<int32_t> edt_exact_, run_;  // UpdateWindow's integer transform
  std::vector<int64_t> zn_, zd_;
  std::vector<uint8_t> marked_col_;  // per window column: holds a mark (UpdateWindow's scratch)
  std::vector<uint8_t> mark_cost_;   // per squared cell distance e in the window: the cost of a mark that far
  // Per map cell: its window cost where no mark is nearer than its wall (lethal on a static lethal cell),
  // and the least squared mark distance at which that holds (mark distances at or above it lose to the wall).
  std::vector<uint8_t> window_static_;
  std::vector<uint32_t> mark_threshold_;
  std::vector<uint8_t> floor_cost_;       // per map cell: min(static cost, the window's formula at its clearance)
};

}  // namespace socnav::baselines
