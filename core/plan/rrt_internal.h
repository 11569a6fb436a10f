// socnav's RRT-Connect (rrt_connect.cc) as MakeOmplPlanner (ompl_planner.cc) reaches it, and its grid
// components.
#pragma once
#include <cstdint>
#include <memory>
#include <vector>

#include "core/layout/layout.h"
#include "core/plan/planner.h"

namespace socnav::plan::internal {

// Labels of the 8-connected components of the cells whose clearance is at least `clearance` (0 elsewhere,
// components from 1), shared by every planner of one layout and clearance. Every state RRT-Connect keeps,
// and every state its motion checks test, lies in such a cell, and the states of one motion are at most half
// a cell apart, so consecutive ones sit in the same or 8-adjacent cells: a path it can find never leaves the
// component of its start. Empty when there are more components than 16-bit labels hold.
std::shared_ptr<const std::vector<uint16_t>> SharedComponents(const std::shared_ptr<const layout::Layout>& layout,
                                                              double clearance);

// Whether a and b (both clear) lie in different components of `labels` (false when the labels are empty).
bool ApartOnGrid(const std::vector<uint16_t>& labels, const layout::Grid& grid, const Vec2& a, const Vec2& b);

// RrtPath::kOwn's planner.
std::unique_ptr<GlobalPlanner> MakeOwnRrtConnect(std::shared_ptr<const layout::Layout> layout, double clearance,
                                                 int iterations);

}  // namespace socnav::plan::internal
