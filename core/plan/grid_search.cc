#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>

#include "core/plan/planner.h"

namespace socnav::plan {

namespace {
constexpr int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1};
constexpr int kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
constexpr double kCost[8] = {1, 1, 1, 1, M_SQRT2, M_SQRT2, M_SQRT2, M_SQRT2};
}  // namespace

const char* PlanErrorName(PlanError e) {
  switch (e) {
    case PlanError::kNone: return "none";
    case PlanError::kStartOccupied: return "start_occupied";
    case PlanError::kGoalOccupied: return "goal_occupied";
    case PlanError::kNoPath: return "no_path";
    case PlanError::kTimeout: return "timeout";
  }
  return "unknown";
}

bool SegmentClearReference(const layout::Grid& grid, const Vec2& p, const Vec2& q, double clearance) {
  // Sample from the lexicographically smaller end so that the answer does not depend on direction.
  const bool swap = q.x() < p.x() || (q.x() == p.x() && q.y() < p.y());
  const Vec2& a = swap ? q : p;
  const Vec2& b = swap ? p : q;
  const double len = (b - a).norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / grid.resolution)));
  for (int i = 0; i <= n; ++i) {
    if (grid.ClearanceAt(a + (b - a) * (static_cast<double>(i) / n)) < clearance) return false;
  }
  return true;
}

// The reference's samples, with runs of them passed untested where the clearance proves them clear: a cell's
// clearance is its centre's distance to the nearest occupied cell (less a constant), so it falls by at most
// the distance between cell centres, and a sample is within half a cell diagonal of its cell's centre. Samples
// within D of a tested sample whose cell has clearance C all keep `clearance` when C - clearance >= D +
// 2 * half diagonal (+ 1e-4 m for float rounding), and they are on the grid when both ends are (the grid is a
// rectangle and the samples lie on a segment). The verdict is the per-sample one.
bool SegmentClear(const layout::Grid& grid, const Vec2& p, const Vec2& q, double clearance) {
  const bool swap = q.x() < p.x() || (q.x() == p.x() && q.y() < p.y());
  const Vec2& a = swap ? q : p;
  const Vec2& b = swap ? p : q;
  const Vec2 d = b - a;
  const double len = d.norm();
  const int n = std::max(1, static_cast<int>(std::ceil(len / grid.resolution)));
  const double step = len / n;
  const double margin = M_SQRT2 * grid.resolution + 1e-4;
  auto cell = [&](int i, int* ix, int* iy) {
    const Vec2 s = a + d * (static_cast<double>(i) / n);
    *ix = static_cast<int>(std::floor((s.x() - grid.origin.x()) / grid.resolution));
    *iy = static_cast<int>(std::floor((s.y() - grid.origin.y()) / grid.resolution));
    return grid.InBounds(*ix, *iy);
  };
  // The ends first, then the samples between by bisection: a blocked sample in the middle of a long segment is
  // found after a few tests (the shortcut pass asks mostly about blocked ones), and a run that the clearance
  // of its middle sample proves clear is passed whole. Any order gives the same verdict.
  auto clear_at = [&](int i, double* c) {
    int ix, iy;
    *c = cell(i, &ix, &iy) ? static_cast<double>(grid.clearance[grid.Index(ix, iy)]) : 0.0;
    return *c >= clearance;
  };
  double c;
  if (!clear_at(0, &c) || !clear_at(n, &c)) return false;
  if (n < 2) return true;
  // Each pop pushes at most two runs of at most half its length: never more than 2 + log2(n) pending runs.
  std::pair<int, int> stack[72];
  int pending = 0;
  stack[pending++] = {1, n - 1};
  while (pending > 0) {
    const auto [lo, hi] = stack[--pending];
    const int mid = (lo + hi) / 2;
    if (!clear_at(mid, &c)) return false;
    // The samples within `spare` of this one keep the clearance (they are all on the grid: both ends are, when
    // the clearance is positive; at a clearance <= 0 every sample passes).
    const double spare = c - clearance - margin;
    const int left = mid - lo, right = hi - mid;
    if (left > 0 && !(spare >= left * step)) stack[pending++] = {lo, mid - 1};
    if (right > 0 && !(spare >= right * step)) stack[pending++] = {mid + 1, hi};
  }
  return true;
}

namespace {
// The path's vertices with points added along each leg every `step` metres at most.
std::vector<Vec2> Densify(const std::vector<Vec2>& path, double step) {
  std::vector<Vec2> out{path.front()};
  for (size_t i = 1; i < path.size(); ++i) {
    const int n = std::max(1, static_cast<int>(std::ceil((path[i] - path[i - 1]).norm() / step)));
    for (int k = 1; k <= n; ++k) out.push_back(path[i - 1] + (path[i] - path[i - 1]) * (double(k) / n));
  }
  return out;
}
}  // namespace

std::vector<Vec2> Shortcut(const layout::Grid& grid, const std::vector<Vec2>& path, double clearance, bool reference) {
  const auto clear = reference ? SegmentClearReference : SegmentClear;
  if (path.size() <= 2) return path;
  // From each kept point, the farthest later point in sight. The first pass runs over the path's own
  // vertices (few, cheap); the next ones over the result densified, alternating direction, so that a leg may
  // end mid-way along another and a detour early in the path is cut as well as one late in it.
  auto greedy = [&](const std::vector<Vec2>& pts) {
    std::vector<Vec2> out{pts.front()};
    size_t i = 0;
    while (i + 1 < pts.size()) {
      size_t j = pts.size() - 1;
      while (j > i + 1 && !clear(grid, pts[i], pts[j], clearance)) --j;
      out.push_back(pts[j]);
      i = j;
    }
    return out;
  };
  std::vector<Vec2> current = greedy(path);
  for (int pass = 0; pass < 2; ++pass) {
    std::reverse(current.begin(), current.end());
    current = greedy(Densify(current, 0.25));
  }
  current.front() = path.front();
  current.back() = path.back();
  return current;
}

std::vector<Vec2> WidenPath(const layout::Grid& grid, const std::vector<Vec2>& path, double tight, double preferred) {
  if (path.size() < 2 || !(preferred > tight)) return path;
  const std::vector<Vec2> dense = Densify(path, 0.1);
  const double reach = preferred - tight, step = grid.resolution;
  auto at = [&](int ix, int iy) {
    return grid.InBounds(ix, iy) ? static_cast<double>(grid.clearance[grid.Index(ix, iy)]) : 0.0;
  };
  std::vector<Vec2> out = dense;
  for (size_t i = 1; i + 1 < out.size(); ++i) {
    Vec2 p = dense[i];
    double c = grid.ClearanceAt(p);
    while (c < preferred && (p - dense[i]).norm() < reach) {
      const int ix = grid.CellX(p.x()), iy = grid.CellY(p.y());
      const Vec2 g((at(ix + 1, iy) - at(ix - 1, iy)) / (2 * step), (at(ix, iy + 1) - at(ix, iy - 1)) / (2 * step));
      const double norm = g.norm();
      if (norm < 0.25) break;  // a ridge, or a plateau of equal clearance
      Vec2 q = p + g * (std::min(step, preferred - c) / norm);
      if ((q - dense[i]).norm() > reach) q = dense[i] + (q - dense[i]) * (reach / (q - dense[i]).norm());
      const double cq = grid.ClearanceAt(q);
      if (cq <= c) break;
      p = q;
      c = cq;
    }
    out[i] = p;
  }
  // Every leg keeps `tight`: a moved point whose leg fails goes back, and so may its neighbour. Each pass
  // moves a point back or ends, so this ends with at most every point back.
  for (bool changed = true; changed;) {
    changed = false;
    for (size_t i = 1; i < out.size(); ++i) {
      if (SegmentClear(grid, out[i - 1], out[i], tight)) continue;
      const size_t j = out[i] != dense[i] ? i : i - 1;
      if (out[j] == dense[j]) continue;  // both as planned (a start closer to a wall than `tight`)
      out[j] = dense[j];
      changed = true;
    }
  }
  return out;
}

std::vector<int> CellsInDisc(const layout::Grid& grid, const Vec2& centre, double radius) {
  std::vector<int> cells;
  const int x0 = grid.CellX(centre.x() - radius), x1 = grid.CellX(centre.x() + radius);
  const int y0 = grid.CellY(centre.y() - radius), y1 = grid.CellY(centre.y() + radius);
  for (int iy = y0; iy <= y1; ++iy) {
    for (int ix = x0; ix <= x1; ++ix) {
      if (grid.InBounds(ix, iy) && (grid.CellCentre(ix, iy) - centre).norm() <= radius) {
        cells.push_back(grid.Index(ix, iy));
      }
    }
  }
  if (cells.empty()) {  // a disc smaller than a cell: its centre's cell
    const int ix = grid.CellX(centre.x()), iy = grid.CellY(centre.y());
    if (grid.InBounds(ix, iy)) cells.push_back(grid.Index(ix, iy));
  }
  return cells;
}

std::vector<float> DistanceField(const layout::Grid& grid, const std::vector<int>& seed_cells, double clearance) {
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<float> dist(grid.occupied.size(), inf);
  using Item = std::pair<float, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  for (int c : seed_cells) {
    if (grid.clearance[c] < clearance) continue;
    dist[c] = 0.0f;
    open.push({0.0f, c});
  }
  const float res = static_cast<float>(grid.resolution);
  while (!open.empty()) {
    auto [d, c] = open.top();
    open.pop();
    if (d > dist[c]) continue;
    const int cx = c % grid.width, cy = c / grid.width;
    for (int k = 0; k < 8; ++k) {
      const int nx = cx + kDx[k], ny = cy + kDy[k];
      if (!grid.InBounds(nx, ny)) continue;
      const int n = grid.Index(nx, ny);
      if (grid.clearance[n] < clearance) continue;
      const float nd = d + res * static_cast<float>(kCost[k]);
      if (nd < dist[n]) {
        dist[n] = nd;
        open.push({nd, n});
      }
    }
  }
  return dist;
}

namespace {

class GridPlanner : public GlobalPlanner {
 public:
  GridPlanner(std::shared_ptr<const layout::Layout> layout, double clearance)
      : layout_(std::move(layout)), clearance_(clearance) {}

  PlanResult Plan(const Vec2& start, const Vec2& goal, uint64_t /*seed*/) override {
    const layout::Grid& g = layout_->grid;
    PlanResult result;
    const int sx = g.CellX(start.x()), sy = g.CellY(start.y()), gx = g.CellX(goal.x()), gy = g.CellY(goal.y());
    if (!g.InBounds(sx, sy) || g.clearance[g.Index(sx, sy)] < clearance_) {
      result.error = PlanError::kStartOccupied;
      return result;
    }
    if (!g.InBounds(gx, gy) || g.clearance[g.Index(gx, gy)] < clearance_) {
      result.error = PlanError::kGoalOccupied;
      return result;
    }
    const int s = g.Index(sx, sy), t = g.Index(gx, gy);
    const float inf = std::numeric_limits<float>::infinity();
    cost_.assign(g.occupied.size(), inf);
    parent_.assign(g.occupied.size(), -1);
    auto h = [&](int c) {
      const double dx = std::abs(c % g.width - gx), dy = std::abs(c / g.width - gy);
      return static_cast<float>(g.resolution * (std::max(dx, dy) + (M_SQRT2 - 1.0) * std::min(dx, dy)));
    };
    using Item = std::pair<float, int>;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
    cost_[s] = 0.0f;
    open.push({h(s), s});
    bool found = false;
    while (!open.empty()) {
      auto [f, c] = open.top();
      open.pop();
      if (c == t) {
        found = true;
        break;
      }
      if (f - h(c) > cost_[c] + 1e-6f) continue;
      const int cx = c % g.width, cy = c / g.width;
      for (int k = 0; k < 8; ++k) {
        const int nx = cx + kDx[k], ny = cy + kDy[k];
        if (!g.InBounds(nx, ny)) continue;
        const int n = g.Index(nx, ny);
        if (g.clearance[n] < clearance_) continue;
        const float nc = cost_[c] + static_cast<float>(g.resolution * kCost[k]);
        if (nc < cost_[n]) {
          cost_[n] = nc;
          parent_[n] = c;
          open.push({nc + h(n), n});
        }
      }
    }
    if (!found) {
      result.error = PlanError::kNoPath;
      return result;
    }
    std::vector<Vec2> cells;
    for (int c = t; c != -1; c = parent_[c]) cells.push_back(g.CellCentre(c % g.width, c / g.width));
    std::reverse(cells.begin(), cells.end());
    cells.front() = start;
    cells.back() = goal;
    result.path = Shortcut(g, cells, clearance_);
    return result;
  }

 private:
  std::shared_ptr<const layout::Layout> layout_;
  double clearance_;
  std::vector<float> cost_;
  std::vector<int> parent_;
};

}  // namespace

std::unique_ptr<GlobalPlanner> MakeGridPlanner(std::shared_ptr<const layout::Layout> layout, double clearance) {
  return std::make_unique<GridPlanner>(std::move(layout), clearance);
}

std::unique_ptr<GlobalPlanner> MakePlanner(const std::string& name, std::shared_ptr<const layout::Layout> layout,
                                           double clearance, int iterations, RrtPath path) {
  if (name == "ompl") return MakeOmplPlanner(std::move(layout), clearance, iterations, path);
  if (name == "grid") return MakeGridPlanner(std::move(layout), clearance);
  return nullptr;
}

}  // namespace socnav::plan
