// PedestrianRouter: where a pedestrian walks next, so that it follows its own shortest path through corridors
// and around corners to its end area while ORCA does the local avoidance.
//
// Built once per layout (one geodesic distance field per end area, at the pedestrians' clearance) and shared
// read-only. A pedestrian aims at a carrot: the point reached by walking `lookahead` metres down the field from
// where it stands, so that it is never bound to a stale path after ORCA pushed it aside.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "core/geom/geom.h"
#include "core/layout/layout.h"

namespace socnav::ped {

class PedestrianRouter {
 public:
  // `clearance`: m kept from walls by the fields (the pedestrian radius plus a margin).
  PedestrianRouter(std::shared_ptr<const layout::Layout> layout, double clearance, double lookahead = 1.5);

  int num_ends() const { return static_cast<int>(fields_.size()); }
  // Geodesic distance (m) from p to end area `end`; +infinity when unreachable.
  double Distance(const geom::Vec2& p, int end) const;
  // The carrot for a pedestrian at p heading for `goal` inside end area `end`: the goal itself once it is
  // within the lookahead, else a point down the field. Falls back to the goal when p is off the field.
  geom::Vec2 Carrot(const geom::Vec2& p, int end, const geom::Vec2& goal) const;

  // The carrot walk is a function of the start cell alone: every field cell's walk end is worked out when
  // the router is built (WorkOutWalks) and read back (the same carrots), and so is the nearest field cell of
  // a cell off the field, the first time it is asked. Off: every carrot is walked step by step, as
  // originally (benchmarks). Set it before the router is shared between threads.
  void set_memoised(bool on) { memoised_ = on; }

 private:
  int FieldCell(const geom::Vec2& p, int end) const;  // p's cell, or the nearest finite one in a small window
  // The finite cell of least distance plus 0.05 per cell of offset within 4 cells of (cx, cy); -1 when none.
  int NearestFiniteCell(int cx, int cy, int end) const;
  std::shared_ptr<const layout::Layout> layout_;
  double lookahead_;
  double inv_resolution_;  // 1 / the grid's resolution
  int WalkFrom(int c, int end) const;  // the steepest-descent walk's last cell from field cell c
  // Fills end area `end`'s walk_end_ for every field cell, as WalkFrom would: the descent steps form a
  // forest, and one depth-first pass over it finds every walk's end by a binary search along the path from
  // the root (O(cells log depth), against a walk of up to 2 lookahead / resolution cells per query).
  void WorkOutWalks(int end);
  // The walk's step from cell (cx, cy): the direction (0-7) of the 8-neighbour lowest below it, 8 when none is.
  int Descent(int cx, int cy, int end) const;
  std::vector<std::vector<float>> fields_;
  bool memoised_ = true;
  // Per end area, per cell: the walk's last cell (worked out when built). For a cell off the field (infinite
  // distance), which starts no walk: FieldCell's answer for it once asked, -1 before, -2 when it has none.
  // Threads racing on a cell store the same value, so relaxed atomics suffice.
  std::vector<std::unique_ptr<std::atomic<int32_t>[]>> walk_end_;
};

}  // namespace socnav::ped
