#include "core/ped/router.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>

#include "core/plan/planner.h"

namespace socnav::ped {

namespace {
constexpr int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
constexpr int kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
constexpr int kStay = 8;
}  // namespace

PedestrianRouter::PedestrianRouter(std::shared_ptr<const layout::Layout> layout, double clearance, double lookahead)
    : layout_(std::move(layout)), lookahead_(lookahead), inv_resolution_(1.0 / layout_->grid.resolution) {
  for (const auto& end : layout_->pedestrian_ends) {
    fields_.push_back(plan::DistanceField(layout_->grid, plan::CellsInDisc(layout_->grid, end.centre, end.radius),
                                          clearance));
    const size_t n = fields_.back().size();
    walk_end_.emplace_back(new std::atomic<int32_t>[n]);
    for (size_t i = 0; i < n; ++i) walk_end_.back()[i].store(-1, std::memory_order_relaxed);
    WorkOutWalks(static_cast<int>(fields_.size()) - 1);
  }
}

void PedestrianRouter::WorkOutWalks(int end) {
  const layout::Grid& g = layout_->grid;
  const auto& f = fields_[end];
  const int n = static_cast<int>(f.size());
  std::atomic<int32_t>* walk_end = walk_end_[end].get();
  // The descent forest: each finite cell's step, and its children (cells whose step lands on it) in CSR form.
  std::vector<int32_t> parent(n, -1), first_child(n + 1, 0);
  for (int y = 0; y < g.height; ++y) {
    for (int x = 0; x < g.width; ++x) {
      const int c = g.Index(x, y);
      if (!std::isfinite(f[c])) continue;
      const int dir = Descent(x, y, end);
      if (dir != kStay) {
        parent[c] = g.Index(x + kDx[dir], y + kDy[dir]);
        ++first_child[parent[c] + 1];
      }
    }
  }
  for (int c = 0; c < n; ++c) first_child[c + 1] += first_child[c];
  std::vector<int32_t> children(first_child[n]), fill(first_child.begin(), first_child.end() - 1);
  for (int c = 0; c < n; ++c) {
    if (parent[c] >= 0) children[fill[parent[c]]++] = c;
  }
  // Depth first from every root (a cell with no lower neighbour), the path from the root in `path`. A walk
  // from path[d] runs down the path while its distance is above target, at most max_moves cells: the
  // distances strictly fall towards the root, so it ends at the last path cell at or below target (binary
  // search), or max_moves cells down, or at the root, whichever comes first on the way.
  const int max_moves = static_cast<int>(2.0 * lookahead_ / g.resolution);
  std::vector<int32_t> path;
  std::vector<float> path_f;
  std::vector<int32_t> next_child;  // per path entry: the next child to visit
  for (int root = 0; root < n; ++root) {
    if (!std::isfinite(f[root]) || parent[root] >= 0) continue;
    path.assign(1, root);
    path_f.assign(1, f[root]);
    next_child.assign(1, first_child[root]);
    walk_end[root].store(root, std::memory_order_relaxed);
    while (!path.empty()) {
      const int c = path.back();
      if (next_child.back() == first_child[c + 1]) {
        path.pop_back();
        path_f.pop_back();
        next_child.pop_back();
        continue;
      }
      const int child = children[next_child.back()++];
      path.push_back(child);
      path_f.push_back(f[child]);
      next_child.push_back(first_child[child]);
      const int d = static_cast<int>(path.size()) - 1;
      const float target = f[child] - static_cast<float>(lookahead_);
      const int below = static_cast<int>(std::upper_bound(path_f.begin(), path_f.end(), target) - path_f.begin()) - 1;
      walk_end[child].store(path[std::max({below, d - max_moves, 0})], std::memory_order_relaxed);
    }
  }
}

int PedestrianRouter::NearestFiniteCell(int cx, int cy, int end) const {
  const layout::Grid& g = layout_->grid;
  const auto& f = fields_[end];
  int best = -1;
  float best_d = std::numeric_limits<float>::infinity();
  for (int dy = -4; dy <= 4; ++dy) {
    for (int dx = -4; dx <= 4; ++dx) {
      const int x = cx + dx, y = cy + dy;
      if (!g.InBounds(x, y)) continue;
      const float d = f[g.Index(x, y)] + 0.05f * std::sqrt(float(dx * dx + dy * dy));
      if (d < best_d) best_d = d, best = g.Index(x, y);
    }
  }
  return best;
}

int PedestrianRouter::FieldCell(const geom::Vec2& p, int end) const {
  const layout::Grid& g = layout_->grid;
  const auto& f = fields_[end];
  const int cx = layout::FloorCells(p.x() - g.origin.x(), g.resolution, inv_resolution_);
  const int cy = layout::FloorCells(p.y() - g.origin.y(), g.resolution, inv_resolution_);  // g.CellX/CellY
  if (!g.InBounds(cx, cy)) return NearestFiniteCell(cx, cy, end);
  const int c = g.Index(cx, cy);
  if (std::isfinite(f[c])) return c;
  // Pushed close to a wall (below the field's clearance): the best finite cell nearby. A cell off the field
  // starts no walk, so its walk slot remembers this answer instead (-2: there is none).
  if (!memoised_) return NearestFiniteCell(cx, cy, end);
  std::atomic<int32_t>& slot = walk_end_[end][c];
  int32_t known = slot.load(std::memory_order_relaxed);
  if (known == -1) {
    known = NearestFiniteCell(cx, cy, end);
    if (known < 0) known = -2;
    slot.store(known, std::memory_order_relaxed);
  }
  return known < 0 ? -1 : known;
}

double PedestrianRouter::Distance(const geom::Vec2& p, int end) const {
  const int c = FieldCell(p, end);
  return c < 0 ? std::numeric_limits<double>::infinity() : fields_[end][c];
}

geom::Vec2 PedestrianRouter::Carrot(const geom::Vec2& p, int end, const geom::Vec2& goal) const {
  const layout::Grid& g = layout_->grid;
  const auto& f = fields_[end];
  int c = FieldCell(p, end);
  if (c < 0 || f[c] <= lookahead_) return goal;
  // A field cell's walk end was worked out with the router (WorkOutWalks).
  c = memoised_ ? walk_end_[end][c].load(std::memory_order_relaxed) : WalkFrom(c, end);
  assert(c >= 0);
  return g.CellCentre(c % g.width, c / g.width);
}

int PedestrianRouter::Descent(int cx, int cy, int end) const {
  const layout::Grid& g = layout_->grid;
  const auto& f = fields_[end];
  int next = g.Index(cx, cy), dir = kStay;
  for (int d = 0; d < 8; ++d) {
    const int x = cx + kDx[d], y = cy + kDy[d];
    if (g.InBounds(x, y) && f[g.Index(x, y)] < f[next]) next = g.Index(x, y), dir = d;
  }
  return dir;
}

int PedestrianRouter::WalkFrom(int c, int end) const {
  const layout::Grid& g = layout_->grid;
  const auto& f = fields_[end];
  const float target = f[c] - static_cast<float>(lookahead_);
  const int max_moves = static_cast<int>(2.0 * lookahead_ / g.resolution);
  int x = c % g.width, y = c / g.width;
  for (int k = 0; k < max_moves && f[c] > target; ++k) {
    const int dir = Descent(x, y, end);
    if (dir == kStay) break;
    x += kDx[dir];
    y += kDy[dir];
    c = g.Index(x, y);
  }
  return c;
}

}  // namespace socnav::ped
