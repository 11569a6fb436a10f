// socnav's RRT-Connect (RrtPath::kOwn): OMPL 1.5's RRTConnect::solve, reproduced step for step over the plane.
//
// What has to match OMPL for the same path to come out (plan_test checks it against OMPL's stock set-up):
// - The loop: each iteration is one budget check, then the tree whose turn it is grows towards a uniform
//   sample (x drawn before y from the plan's generator); when it grew, the other tree grows towards the new
//   node until it reaches it or is trapped. The goal tree gets its root in the first iteration.
// - Growing: the nearest node (squared distance, the first added among equals), a step of at most the range
//   (interpolated from the node towards the target), the motion checked from the node out in the start tree
//   and from the new state in to the node in the goal tree (the new state first); a new node otherwise.
// - Motion checks: the end state, then the states between at OMPL's resolution (as many segments as the
//   distance over the longest valid segment, rounded up), in any order: the verdict is whether all are clear.
// - The solution: the start tree's branch up to the joining node's parent (or, when the start tree's side is
//   its root, the goal side's parent), then the goal tree's branch down to the goal.
// - The constants: the range (OMPL's default, a fraction of the world's diagonal) and the longest valid
//   segment come from OMPL's own state space, so they are the same numbers.
// What it leaves out, with no effect on the path: OMPL's per-node allocations, virtual distance and validity
// calls, the problem definition and path objects, and the distance between the trees that RRTConnect keeps
// for reporting (one more nearest-node query per connection attempt).
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <utility>

#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/tools/config/MagicConstants.h>

#include "core/base/rng.h"
#include "core/plan/planner.h"
#include "core/plan/rrt_internal.h"

namespace socnav::plan {
namespace internal {

namespace {

std::vector<uint16_t> ClearComponents(const layout::Grid& g, double clearance) {
  std::vector<uint16_t> label(static_cast<size_t>(g.width) * g.height, 0);
  std::vector<int> stack;
  int next = 1;
  for (int seed = 0; seed < static_cast<int>(label.size()); ++seed) {
    if (label[seed] != 0 || !(g.clearance[seed] >= clearance)) continue;
    if (next > 65535) return {};
    label[seed] = static_cast<uint16_t>(next);
    stack.assign(1, seed);
    while (!stack.empty()) {
      const int c = stack.back();
      stack.pop_back();
      const int cx = c % g.width, cy = c / g.width;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int x = cx + dx, y = cy + dy;
          if (!g.InBounds(x, y)) continue;
          const int k = g.Index(x, y);
          if (label[k] != 0 || !(g.clearance[k] >= clearance)) continue;
          label[k] = static_cast<uint16_t>(next);
          stack.push_back(k);
        }
      }
    }
    ++next;
  }
  return label;
}

enum class Grow { kTrapped, kAdvanced, kReached };

// One tree: node i at (xy[2i], xy[2i + 1]) with parent[i] (-1 at the root), in the order nodes were added.
struct Tree {
  std::vector<double> xy;
  std::vector<int> parent;
  void Clear() {
    xy.clear();
    parent.clear();
  }
  int Add(double x, double y, int p) {
    xy.push_back(x);
    xy.push_back(y);
    parent.push_back(p);
    return static_cast<int>(parent.size()) - 1;
  }
  // The node nearest (x, y); the first added among equally near ones.
  int Nearest(double x, double y) const {
    double best = std::numeric_limits<double>::infinity();
    int pos = 0;
    const int n = static_cast<int>(parent.size());
    const double* p = xy.data();
    for (int i = 0; i < n; ++i) {
      const double dx = p[2 * i] - x, dy = p[2 * i + 1] - y;
      const double d = dx * dx + dy * dy;
      if (d < best) best = d, pos = i;
    }
    return pos;
  }
};

class OwnRrtConnect : public GlobalPlanner {
 public:
  OwnRrtConnect(std::shared_ptr<const layout::Layout> layout, double clearance, int iterations)
      : layout_(std::move(layout)), grid_(layout_->grid), clearance_(clearance), iterations_(iterations) {
    // The constants OMPL derives for this space (ompl_planner.cc sets it up the same way).
    ompl::base::RealVectorStateSpace space(2);
    ompl::base::RealVectorBounds bounds(2);
    bounds.setLow(0, layout_->world_min.x());
    bounds.setLow(1, layout_->world_min.y());
    bounds.setHigh(0, layout_->world_max.x());
    bounds.setHigh(1, layout_->world_max.y());
    space.setBounds(bounds);
    const Vec2 size = layout_->world_max - layout_->world_min;
    space.setLongestValidSegmentFraction(0.5 * grid_.resolution / size.maxCoeff());
    space.setup();
    segment_ = space.getLongestValidSegmentLength();
    range_ = space.getMaximumExtent() * ompl::magic::MAX_MOTION_LENGTH_AS_SPACE_EXTENT_FRACTION;
    low_[0] = layout_->world_min.x();
    low_[1] = layout_->world_min.y();
    high_[0] = layout_->world_max.x();
    high_[1] = layout_->world_max.y();
    components_ = SharedComponents(layout_, clearance_);
  }

  PlanResult Plan(const Vec2& start, const Vec2& goal, uint64_t seed) override {
    PlanResult result;
    if (grid_.ClearanceAt(start) < clearance_) {
      result.error = PlanError::kStartOccupied;
      return result;
    }
    if (grid_.ClearanceAt(goal) < clearance_) {
      result.error = PlanError::kGoalOccupied;
      return result;
    }
    if (components_ && ApartOnGrid(*components_, grid_, start, goal)) {
      result.error = PlanError::kNoPath;
      return result;
    }
    rng_.Seed(seed);
    trees_[0].Clear();
    trees_[1].Clear();
    trees_[0].Add(start.x(), start.y(), -1);
    bool start_turn = true;
    for (int it = 0; it < iterations_; ++it) {
      const int grown = start_turn ? 0 : 1;
      start_turn = !start_turn;
      const int other = 1 - grown;
      if (trees_[1].parent.empty()) trees_[1].Add(goal.x(), goal.y(), -1);
      double target[2];
      for (int i = 0; i < 2; ++i) target[i] = rng_.Uniform(low_[i], high_[i]);
      int added = -1;
      const Grow gs = GrowTree(grown, target, &added);
      if (gs == Grow::kTrapped) continue;
      if (gs != Grow::kReached) {  // the connection aims at the new node
        target[0] = trees_[grown].xy[2 * added];
        target[1] = trees_[grown].xy[2 * added + 1];
      }
      int joined = -1;
      Grow gc = GrowTree(other, target, &joined);
      while (gc == Grow::kAdvanced) gc = GrowTree(other, target, &joined);
      if (gc != Grow::kReached) continue;
      // The two nodes at the joint hold the same state; the path keeps one of them.
      int s = other == 0 ? joined : added, g = other == 0 ? added : joined;
      if (trees_[0].parent[s] >= 0) {
        s = trees_[0].parent[s];
      } else {
        g = trees_[1].parent[g];
      }
      std::vector<Vec2> points;
      const Tree& from = trees_[0];
      const Tree& to = trees_[1];
      for (int k = s; k >= 0; k = from.parent[k]) points.emplace_back(from.xy[2 * k], from.xy[2 * k + 1]);
      std::reverse(points.begin(), points.end());
      for (int k = g; k >= 0; k = to.parent[k]) points.emplace_back(to.xy[2 * k], to.xy[2 * k + 1]);
      result.path = Shortcut(grid_, points, clearance_);
      return result;
    }
    result.error = PlanError::kTimeout;
    return result;
  }

 private:
  double Clearance(double x, double y) const {
    const int ix = static_cast<int>(std::floor((x - grid_.origin.x()) / grid_.resolution));
    const int iy = static_cast<int>(std::floor((y - grid_.origin.y()) / grid_.resolution));
    return grid_.InBounds(ix, iy) ? grid_.clearance[grid_.Index(ix, iy)] : 0.0;
  }
  bool Valid(double x, double y) const { return Clearance(x, y) >= clearance_; }
  bool DiscInGrid(double x, double y, double r) const {
    return x - r >= grid_.origin.x() && y - r >= grid_.origin.y() &&
           x + r < grid_.origin.x() + grid_.width * grid_.resolution &&
           y + r < grid_.origin.y() + grid_.height * grid_.resolution;
  }

  // Whether the states strictly between a and b are clear (OMPL's motion check at its resolution, from a to
  // b; the ends are the caller's). A motion is valid when every one of its states is, whatever the order
  // they are tested in: bisection finds a blocked one early. Runs of states are passed untested when a
  // tested state's clearance proves them clear: the clearance is a distance to the nearest occupied cell
  // (less half a cell), so it falls by at most the distance moved between cell centres, and a state's cell
  // centre is within half a cell diagonal h of it; a run of states within D of a tested state whose cell has
  // clearance C is all clear when C - clearance >= D + 2h (+ 1e-4 m for float rounding) and the disc stays
  // on the grid. The verdict is the per-state one.
  bool BetweenClear(const double* a, const double* b) {
    const double ex = a[0] - b[0], ey = a[1] - b[1];
    const double length = std::sqrt(ex * ex + ey * ey);
    const int nd = static_cast<int>(static_cast<unsigned>(std::ceil(length / segment_)));
    if (nd < 2) return true;
    const double step = length / nd;  // within rounding of the validator's hypot: the margin covers it
    const double margin = std::sqrt(2.0) * grid_.resolution + 1e-4;
    stack_.clear();
    stack_.emplace_back(1, nd - 1);
    while (!stack_.empty()) {
      const auto [lo, hi] = stack_.back();
      stack_.pop_back();
      const int mid = (lo + hi) / 2;
      const double t = static_cast<double>(mid) / static_cast<double>(nd);
      const double x = a[0] + (b[0] - a[0]) * t, y = a[1] + (b[1] - a[1]) * t;
      const double clear = Clearance(x, y);
      if (!(clear >= clearance_)) return false;
      const double reach = std::max(mid - lo, hi - mid) * step + margin;
      if (clear - clearance_ >= reach && DiscInGrid(x, y, reach)) continue;
      if (lo < mid) stack_.emplace_back(lo, mid - 1);
      if (hi > mid) stack_.emplace_back(mid + 1, hi);
    }
    return true;
  }

  // Grows tree `t` (0 start, 1 goal) from its node nearest `target` by at most the range; *added is the new
  // node when it grew.
  Grow GrowTree(int t, const double* target, int* added) {
    Tree& tree = trees_[t];
    const int near = tree.Nearest(target[0], target[1]);
    const double n[2] = {tree.xy[2 * near], tree.xy[2 * near + 1]};
    const double dx = n[0] - target[0], dy = n[1] - target[1];
    const double d = std::sqrt(dx * dx + dy * dy);
    double to[2] = {target[0], target[1]};
    bool reach = true;
    if (d > range_) {
      const double f = range_ / d;
      to[0] = n[0] + (target[0] - n[0]) * f;
      to[1] = n[1] + (target[1] - n[1]) * f;
      // OMPL's guard against an interpolation that did not move (states equal within 2 epsilon).
      const double eps = 2.0 * std::numeric_limits<double>::epsilon();
      if (std::fabs(n[0] - to[0]) <= eps && std::fabs(n[1] - to[1]) <= eps) return Grow::kTrapped;
      reach = false;
    }
    // OMPL checks the motion from the node out in the start tree, and from the new state in to the node in the
    // goal tree; either way the new state first (the node is known to be clear).
    if (!Valid(to[0], to[1])) return Grow::kTrapped;
    if (!(t == 0 ? BetweenClear(n, to) : BetweenClear(to, n))) return Grow::kTrapped;
    *added = tree.Add(to[0], to[1], near);
    return reach ? Grow::kReached : Grow::kAdvanced;
  }

  std::shared_ptr<const layout::Layout> layout_;
  const layout::Grid& grid_;
  double clearance_;
  int iterations_;
  double segment_ = 0.0, range_ = 0.0;
  double low_[2], high_[2];
  Rng rng_;
  Tree trees_[2];  // start, goal
  std::vector<std::pair<int, int>> stack_;
  std::shared_ptr<const std::vector<uint16_t>> components_;
};

}  // namespace

// An entry is live only while a planner holds its labels, and that planner holds the layout, so a live
// entry's address is never that of another layout.
std::shared_ptr<const std::vector<uint16_t>> SharedComponents(const std::shared_ptr<const layout::Layout>& layout,
                                                              double clearance) {
  static std::mutex mu;
  static std::map<std::pair<const layout::Layout*, double>, std::weak_ptr<const std::vector<uint16_t>>> cache;
  std::lock_guard<std::mutex> lock(mu);
  auto& slot = cache[{layout.get(), clearance}];
  if (auto labels = slot.lock()) return labels;
  auto labels = std::make_shared<const std::vector<uint16_t>>(ClearComponents(layout->grid, clearance));
  slot = labels;
  for (auto it = cache.begin(); it != cache.end();) it = it->second.expired() ? cache.erase(it) : std::next(it);
  return labels;
}

bool ApartOnGrid(const std::vector<uint16_t>& labels, const layout::Grid& g, const Vec2& a, const Vec2& b) {
  return !labels.empty() &&
         labels[g.Index(g.CellX(a.x()), g.CellY(a.y()))] != labels[g.Index(g.CellX(b.x()), g.CellY(b.y()))];
}

std::unique_ptr<GlobalPlanner> MakeOwnRrtConnect(std::shared_ptr<const layout::Layout> layout, double clearance,
                                                 int iterations) {
  return std::make_unique<OwnRrtConnect>(std::move(layout), clearance, iterations);
}

}  // namespace internal
}  // namespace socnav::plan
