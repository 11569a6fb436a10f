#include "core/baselines/ros_nav.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <queue>

#include "core/base/json_util.h"
#include "core/env/nav_env.h"

namespace socnav::baselines {

using geom::Vec2;

Status RosNavParams::Validate() const {
  const CostmapParams& c = costmap;
  if (!(c.robot_radius > 0)) return Status::Error("robot_radius: must be positive");
  if (!(c.footprint_padding >= 0)) return Status::Error("footprint_padding: must be >= 0");
  if (!(c.inflation_radius > c.inscribed_radius())) return Status::Error("inflation_radius: must exceed the inscribed radius");
  if (!(c.cost_scaling_factor > 0)) return Status::Error("cost_scaling_factor: must be positive");
  if (!(c.local_size >= 2.0 && c.local_size <= 20.0)) return Status::Error("local_size: must be in [2, 20] m");
  if (!(planner_frequency > 0)) return Status::Error("planner_frequency: must be positive");
  if (!(controller_patience > 0) || !(planner_patience > 0)) return Status::Error("patience: must be positive");
  if (!(sim_time > 0 && sim_time <= 10)) return Status::Error("sim_time: must be in (0, 10] s");
  if (!(sim_granularity > 0) || !(angular_sim_granularity > 0)) return Status::Error("sim_granularity: must be positive");
  if (vx_samples < 1 || vth_samples < 1 || vx_samples > 100 || vth_samples > 100) {
    return Status::Error("vx_samples, vth_samples: must be in [1, 100]");
  }
  if (path_distance_bias < 0 || goal_distance_bias < 0 || occdist_scale < 0) return Status::Error("biases: must be >= 0");
  return Status::Ok();
}

Result<RosNavParams> RosNavParams::FromJson(const nlohmann::json& j) {
  RosNavParams p;
  using F = json_util::NumberField;
  if (Status s = json_util::ReadNumberFields(
          j, "params",
          {F{"footprint_padding", &p.costmap.footprint_padding}, F{"inflation_radius", &p.costmap.inflation_radius},
           F{"cost_scaling_factor", &p.costmap.cost_scaling_factor}, F{"obstacle_range", &p.costmap.obstacle_range},
           F{"raytrace_range", &p.costmap.raytrace_range}, F{"local_size", &p.costmap.local_size},
           F{"planner_frequency", &p.planner_frequency}, F{"planner_patience", &p.planner_patience},
           F{"controller_patience", &p.controller_patience}, F{"sim_time", &p.sim_time},
           F{"vx_samples", nullptr, &p.vx_samples, 1, 100}, F{"vth_samples", nullptr, &p.vth_samples, 1, 100},
           F{"min_vel_x", &p.min_vel_x}, F{"path_distance_bias", &p.path_distance_bias},
           F{"goal_distance_bias", &p.goal_distance_bias}, F{"occdist_scale", &p.occdist_scale},
           F{"forward_point_distance", &p.forward_point_distance}});
      !s.ok())
    return s;
  if (Status s = p.Validate(); !s.ok()) return s.Context("params");
  return p;
}

RosNavPolicy::RosNavPolicy(const RosNavParams& params) : params_(params) {}

void RosNavPolicy::BeginEpisode(const env::NavEnv& env) {
  const env::EnvConfig& config = env.Config();
  if (layout_ != &env.Layout() || !costmap_ || costmap_->params().robot_radius != config.robot.radius) {
    layout_ = &env.Layout();
    CostmapParams cp = params_.costmap;
    cp.robot_radius = config.robot.radius;
    costmap_ = std::make_unique<Costmap>(*layout_, cp);
  }
  costmap_->ClearObstacles();
  guided_.Forget();
  plan_.clear();
  time_ = 0.0;
  last_plan_time_ = -1e9;
  last_valid_time_ = last_plan_ok_time_ = 0.0;
  aborted_ = false;
  goal_ = env.Goal();
  last_ = {};
}

bool RosNavPolicy::PlanDijkstraReference(const Costmap& costmap, const Vec2& start, const Vec2& goal,
                                         double neutral_cost, double cost_factor, std::vector<Vec2>* path) {
  const layout::Grid& g = costmap.grid();
  const int sx = g.CellX(start.x()), sy = g.CellY(start.y());
  const int gx = g.CellX(goal.x()), gy = g.CellY(goal.y());
  if (!g.InBounds(sx, sy) || !g.InBounds(gx, gy) || costmap.Cost(gx, gy) >= kInscribedCost) return false;
  const int n = g.width * g.height;
  thread_local std::vector<float> dist;
  thread_local std::vector<int> parent;
  dist.assign(n, std::numeric_limits<float>::infinity());
  parent.assign(n, -1);
  using Item = std::pair<float, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  const int goal_idx = g.Index(gx, gy), start_idx = g.Index(sx, sy);
  dist[goal_idx] = 0;
  open.push({0.0f, goal_idx});
  static const int kDx[8] = {1, -1, 0, 0, 1, 1, -1, -1}, kDy[8] = {0, 0, 1, -1, 1, -1, 1, -1};
  static const float kLen[8] = {1, 1, 1, 1, 1.41421356f, 1.41421356f, 1.41421356f, 1.41421356f};
  bool found = false;
  while (!open.empty()) {
    const auto [d, c] = open.top();
    open.pop();
    if (d > dist[c]) continue;
    if (c == start_idx) {
      found = true;
      break;
    }
    const int cx = c % g.width, cy = c / g.width;
    for (int k = 0; k < 8; ++k) {
      const int nx = cx + kDx[k], ny = cy + kDy[k];
      if (!g.InBounds(nx, ny)) continue;
      const int ni = g.Index(nx, ny);
      const uint8_t cost = costmap.Cost(nx, ny);
      // The robot's own cell is always enterable (global_planner clears the robot's cell).
      if (cost >= kInscribedCost && ni != start_idx) continue;
      const float nd = d + kLen[k] * static_cast<float>(neutral_cost + cost_factor * (ni == start_idx ? 0 : cost));
      if (nd < dist[ni]) {
        dist[ni] = nd;
        parent[ni] = c;
        open.push({nd, ni});
      }
    }
  }
  if (!found) return false;
  path->clear();
  for (int c = start_idx; c >= 0; c = parent[c]) {
    path->push_back(g.CellCentre(c % g.width, c / g.width));
    if (c == goal_idx) break;
  }
  path->push_back(goal);
  return true;
}

namespace {

// A monotone priority queue of Dijkstra's keys, (distance bits << 32) | cell, popped smallest first: every
// pushed key's distance must be >= the last popped one's. A radix heap on the distance bits alone (32
// buckets by the highest bit that differs from the last popped distance, instead of 64 over the whole key):
// the cell bits then add no bucket moves. Bucket 0 holds the keys of the last popped distance, kept sorted
// descending, so that equal distances pop in ascending cell order, as the whole key orders them.
class RadixHeap {
 public:
  void Clear() {
    for (auto& b : buckets_) b.clear();
    last_ = 0;
    size_ = 0;
    nonempty_ = 0;
  }
  bool Empty() const { return size_ == 0; }
  void Push(uint64_t key) {
    const int b = Bucket(key);
    if (b == 0) {
      // The first key (distance 0, the goal) lands here; Dijkstra's later keys never do (its edge weights are
      // positive), but the bucket stays sorted for any monotone use.
      std::vector<uint64_t>& z = buckets_[0];
      z.insert(std::upper_bound(z.begin(), z.end(), key, std::greater<uint64_t>()), key);
    } else {
      buckets_[b].push_back(key);
    }
    nonempty_ |= uint64_t{1} << b;
    ++size_;
  }
  uint64_t Pop() {
    if (buckets_[0].empty()) {
      const int i = __builtin_ctzll(nonempty_);  // the first non-empty bucket
      std::vector<uint64_t>& b = buckets_[i];
      last_ = static_cast<uint32_t>(*std::min_element(b.begin(), b.end()) >> 32);
      for (uint64_t k : b) {
        const int to = Bucket(k);
        buckets_[to].push_back(k);
        nonempty_ |= uint64_t{1} << to;
      }
      b.clear();
      nonempty_ &= ~(uint64_t{1} << i);
      std::vector<uint64_t>& z = buckets_[0];
      if (z.size() > 1) std::sort(z.begin(), z.end(), std::greater<uint64_t>());
    }
    const uint64_t k = buckets_[0].back();
    buckets_[0].pop_back();
    if (buckets_[0].empty()) nonempty_ &= ~uint64_t{1};
    --size_;
    return k;
  }

 private:
  int Bucket(uint64_t key) const {
    const uint32_t d = static_cast<uint32_t>(key >> 32);
    return d == last_ ? 0 : 32 - __builtin_clz(d ^ last_);
  }
  std::vector<uint64_t> buckets_[33];
  uint32_t last_ = 0;  // the distance bits of the last redistribution's minimum
  size_t size_ = 0;
  uint64_t nonempty_ = 0;  // bit b: buckets_[b] holds keys
};

// A bucket queue (Dial's) over keys that only grow: cells filed by floor(f * kBucketsPerUnit) in a ring of
// kRing buckets, popped bucket by bucket (last in, first out within one). It suits a search where no key
// pushed is below the current bucket or kRing buckets or more above it (Push says false then).
class BucketQueue {
 public:
  static constexpr int kBucketsPerUnit = 16;
  static constexpr int64_t kRing = 1 << 16;
  BucketQueue() : head_(kRing, -1), bits_(kRing / 64, 0) {}
  void Clear() {
    for (size_t w = 0; w < bits_.size(); ++w) {
      for (uint64_t b = bits_[w]; b; b &= b - 1) head_[w * 64 + __builtin_ctzll(b)] = -1;
      bits_[w] = 0;
    }
    cell_.clear();
    next_.clear();
    size_ = 0;
    cur_ = -1;
  }
  bool Empty() const { return size_ == 0; }
  static int64_t Bucket(float f) { return static_cast<int64_t>(std::floor(static_cast<double>(f) * kBucketsPerUnit)); }
  bool Push(int cell, int64_t bucket) {
    if (cur_ < 0) cur_ = bucket;
    if (bucket < cur_ || bucket - cur_ >= kRing) return false;
    const size_t slot = static_cast<size_t>(bucket & (kRing - 1));
    cell_.push_back(cell);
    next_.push_back(head_[slot]);
    head_[slot] = static_cast<int>(cell_.size()) - 1;
    bits_[slot / 64] |= uint64_t{1} << (slot % 64);
    ++size_;
    return true;
  }
  int Pop() {
    size_t slot = static_cast<size_t>(cur_ & (kRing - 1));
    if (head_[slot] < 0) {
      // The next non-empty bucket, round the ring from the current one.
      size_t w = slot / 64;
      uint64_t b = bits_[w] & (~uint64_t{0} << (slot % 64));
      while (b == 0) {
        w = (w + 1) % bits_.size();
        b = bits_[w];
      }
      const size_t next = w * 64 + __builtin_ctzll(b);
      cur_ += static_cast<int64_t>((next - slot) & (kRing - 1));
      slot = next;
    }
    const int e = head_[slot];
    head_[slot] = next_[e];
    if (head_[slot] < 0) bits_[slot / 64] &= ~(uint64_t{1} << (slot % 64));
    --size_;
    return cell_[e];
  }

 private:
  std::vector<int> head_;       // per slot: its last entry, -1 when empty
  std::vector<uint64_t> bits_;  // per slot: non-empty
  std::vector<int> cell_, next_;  // entries: the cell, the slot's entry before it
  size_t size_ = 0;
  int64_t cur_ = -1;  // the bucket of the last pop (the first push's before any)
};

uint32_t FloatBits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  return u;
}
float BitsFloat(uint32_t u) {
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

// Costs on the map padded with a lethal ring (cell (x, y) at (y + 1) * (width + 2) + x + 1): `layer` (a
// per-map-cell layer of `costmap`), overwritten by the window's costs when `window`.
void PaddedCosts(const Costmap& costmap, const std::vector<uint8_t>& layer, bool window, std::vector<uint8_t>* out) {
  const layout::Grid& g = costmap.grid();
  const int W = g.width, H = g.height, PW = W + 2;
  std::vector<uint8_t>& cost = *out;
  cost.assign(static_cast<size_t>(PW) * (H + 2), kLethalCost);
  for (int y = 0; y < H; ++y) {
    std::memcpy(&cost[static_cast<size_t>(y + 1) * PW + 1], &layer[static_cast<size_t>(y) * W], W);
  }
  if (!window) return;
  const int wn = costmap.window_size(), wx0 = costmap.window_x0(), wy0 = costmap.window_y0();
  const std::vector<uint8_t>& wc = costmap.window_costs();
  for (int y = std::max(0, wy0); y < std::min(H, wy0 + wn); ++y) {
    for (int x = std::max(0, wx0); x < std::min(W, wx0 + wn); ++x) {
      cost[static_cast<size_t>(y + 1) * PW + x + 1] = wc[static_cast<size_t>(y - wy0) * wn + (x - wx0)];
    }
  }
}

// Edge weight per cell cost, as the reference computes it.
void EdgeWeights(double neutral_cost, double cost_factor, float* weight) {
  for (int c = 0; c < 256; ++c) weight[c] = static_cast<float>(neutral_cost + cost_factor * c);
}

constexpr float kLen[8] = {1, 1, 1, 1, 1.41421356f, 1.41421356f, 1.41421356f, 1.41421356f};

// The distance to padded cell `ni` through a neighbour at distance d, ni being that neighbour's k-th (kLen[k]
// away), as the reference sums it; +inf where the planner does not enter ni (inscribed or lethal, except
// the robot's own cell `start`, entered at the neutral cost).
inline float Through(float d, int k, int ni, int start, const uint8_t* cost, const float* weight) {
  const uint8_t c = cost[ni];
  if (c >= kInscribedCost && ni != start) return std::numeric_limits<float>::infinity();
  return d + kLen[k] * weight[ni == start ? 0 : c];
}

}  // namespace

// The same search as PlanDijkstraReference, faster. The reference pops its queue in the order of (distance,
// cell index), a total order (a cell is pushed again only with a strictly smaller distance, so no two
// entries are equal); this one pops in that same order, with the key (float bits of the distance, which
// order like the non-negative floats, then the cell index) from a radix heap, and reads costs from a copy of
// the costmap padded with a lethal border instead of bounds-checked look-ups. Same pops, same relaxations
// in the same order with the same float arithmetic: the same distances, parents and path.
bool RosNavPolicy::PlanDijkstra(const Costmap& costmap, const Vec2& start, const Vec2& goal, double neutral_cost,
                                double cost_factor, std::vector<Vec2>* path) {
  const layout::Grid& g = costmap.grid();
  const int sx = g.CellX(start.x()), sy = g.CellY(start.y());
  const int gx = g.CellX(goal.x()), gy = g.CellY(goal.y());
  if (!g.InBounds(sx, sy) || !g.InBounds(gx, gy) || costmap.Cost(gx, gy) >= kInscribedCost) return false;
  const int W = g.width, H = g.height, PW = W + 2;
  const size_t n = static_cast<size_t>(PW) * (H + 2);
  thread_local std::vector<uint8_t> cost;
  PaddedCosts(costmap, costmap.static_costs(), true, &cost);
  float weight[256];
  EdgeWeights(neutral_cost, cost_factor, weight);
  thread_local std::vector<float> dist;
  thread_local std::vector<int> parent;
  thread_local RadixHeap open;
  dist.assign(n, std::numeric_limits<float>::infinity());
  parent.assign(n, -1);
  open.Clear();
  const int goal_idx = (gy + 1) * PW + gx + 1, start_idx = (sy + 1) * PW + sx + 1;
  dist[goal_idx] = 0;
  open.Push(static_cast<uint64_t>(goal_idx));
  const int off[8] = {1, -1, PW, -PW, 1 + PW, 1 - PW, -1 + PW, -1 - PW};
  bool found = false;
  while (!open.Empty()) {
    const uint64_t key = open.Pop();
    const float d = BitsFloat(static_cast<uint32_t>(key >> 32));
    const int c = static_cast<int>(key & 0xffffffffu);
    if (d > dist[c]) continue;
    if (c == start_idx) {
      found = true;
      break;
    }
    for (int k = 0; k < 8; ++k) {
      const int ni = c + off[k];
      const float nd = Through(d, k, ni, start_idx, cost.data(), weight);
      if (nd < dist[ni]) {
        dist[ni] = nd;
        parent[ni] = c;
        open.Push((static_cast<uint64_t>(FloatBits(nd)) << 32) | static_cast<uint32_t>(ni));
      }
    }
  }
  if (!found) return false;
  path->clear();
  for (int c = start_idx; c >= 0; c = parent[c]) {
    path->push_back(g.CellCentre(c % PW - 1, c / PW - 1));
    if (c == goal_idx) break;
  }
  path->push_back(goal);
  return true;
}

namespace {
constexpr float kGuideLambda = 0.98f;
constexpr float kGuideMax = 2097152.0f;  // 2^21: distances and potentials stay below it
constexpr float kInfF = std::numeric_limits<float>::infinity();
}  // namespace

bool GuidedDijkstra::Prepare(const Costmap& costmap, const Vec2& landmark, const Vec2& goal, double neutral_cost,
                             double cost_factor) {
  const layout::Grid& g = costmap.grid();
  const int PW = g.width + 2;
  const int lx = g.CellX(landmark.x()), ly = g.CellY(landmark.y());
  const int gx = g.CellX(goal.x()), gy = g.CellY(goal.y());
  // The key Plan compares: set also when the field cannot be built, so that it is not tried again for this
  // goal (but see below).
  field_.clear();
  costmap_ = &costmap;
  goal_idx_ = (gy + 1) * PW + gx + 1;
  neutral_ = neutral_cost;
  factor_ = cost_factor;
  if (!g.InBounds(lx, ly) || !g.InBounds(gx, gy)) return false;
  thread_local std::vector<uint8_t> floor;
  PaddedCosts(costmap, costmap.floor_costs(), false, &floor);
  float weight[256];
  EdgeWeights(neutral_cost, cost_factor, weight);
  const int off[8] = {1, -1, PW, -PW, 1 + PW, 1 - PW, -1 + PW, -1 - PW};
  const int lidx = (ly + 1) * PW + lx + 1, gidx = goal_idx_;
  // Distances to the landmark along the planner's edges (u -> v costs len * weight[cost of v]): Dijkstra
  // from the landmark over reversed edges, on the floor costs. It stops a little past the goal's distance:
  // the guided search never needs the potential of cells much farther.
  field_.assign(floor.size(), kInfF);
  thread_local RadixHeap open;
  open.Clear();
  field_[lidx] = 0;
  open.Push(static_cast<uint64_t>(lidx));
  stop_ = kInfF;
  while (!open.Empty()) {
    const uint64_t key = open.Pop();
    const float d = BitsFloat(static_cast<uint32_t>(key >> 32));
    const int v = static_cast<int>(key & 0xffffffffu);
    if (d > field_[v]) continue;
    if (d >= stop_) break;
    if (v == gidx) stop_ = std::min(kGuideMax, 1.05f * d + 10.0f * static_cast<float>(neutral_cost));
    // Edges into v exist where the planner may enter v; the landmark's own are kept whatever its cost (its
    // cell may be in an obstacle's inscribed band: the potential only needs the triangle inequality).
    if (floor[v] >= kInscribedCost && v != lidx) continue;
    const float w = weight[floor[v] >= kInscribedCost ? 0 : floor[v]];
    for (int k = 0; k < 8; ++k) {
      const int u = v + off[k];
      // Only cells the planner may enter need a potential (and the robot's, which the search sets to 0).
      if (floor[u] >= kInscribedCost) continue;
      const float nd = d + kLen[k] * w;
      if (nd < field_[u]) {
        field_[u] = nd;
        open.Push((static_cast<uint64_t>(FloatBits(nd)) << 32) | static_cast<uint32_t>(u));
      }
    }
  }
  if (!(field_[gidx] < kGuideMax)) {
    field_.clear();
    // From a landmark in an obstacle's inscribed band the search may have been cut short by the band: let
    // Plan try again from its next start. Elsewhere the goal cannot reach the landmark: not again.
    if (floor[lidx] >= kInscribedCost) costmap_ = nullptr;
    return false;
  }
  return true;
}

GuidedDijkstra::Verdict GuidedDijkstra::Plan(const Costmap& costmap, const Vec2& start, const Vec2& goal,
                                             double neutral_cost, double cost_factor, std::vector<Vec2>* path) {
  last_pops_ = 0;
  const layout::Grid& g = costmap.grid();
  const int sx = g.CellX(start.x()), sy = g.CellY(start.y());
  const int gx = g.CellX(goal.x()), gy = g.CellY(goal.y());
  if (!g.InBounds(sx, sy) || !g.InBounds(gx, gy) || costmap.Cost(gx, gy) >= kInscribedCost) return Verdict::kNoPath;
  const int PW = g.width + 2;
  const int goal_idx = (gy + 1) * PW + gx + 1, start_idx = (sy + 1) * PW + sx + 1;
  if (start_idx == goal_idx) return Verdict::kUnguided;
  if (costmap_ != &costmap || goal_idx_ != goal_idx || neutral_ != neutral_cost || factor_ != cost_factor) {
    Prepare(costmap, start, goal, neutral_cost, cost_factor);
  }
  if (field_.empty()) return Verdict::kUnguided;  // no field for this goal (Prepare failed)
  thread_local std::vector<uint8_t> cost;
  PaddedCosts(costmap, costmap.static_costs(), true, &cost);
  float weight[256];
  EdgeWeights(neutral_cost, cost_factor, weight);
  const int off[8] = {1, -1, PW, -PW, 1 + PW, 1 - PW, -1 + PW, -1 - PW};
  // D: the potential is lambda * max(0, L' - D) with L' = min(L, F), finite everywhere (F is: Prepare
  // reached the goal). min(L, F) is consistent on the floor, so on today's costs; the last step into the
  // robot's cell costs len * weight[0] (the neutral cost), and D keeps h(u) <= lambda * that for every
  // neighbour u the search can come from.
  auto capped = [&](int c) { return std::min(field_[c], stop_); };
  double D = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < 8; ++k) {
    const int u = start_idx + off[k];
    if (cost[u] >= kInscribedCost) continue;
    D = std::max(D, static_cast<double>(capped(u)) - kLen[k] * static_cast<double>(weight[0]));
  }
  // No neighbour to come from: PlanDijkstra's search ends without reaching the robot.
  if (D == -std::numeric_limits<double>::infinity()) return Verdict::kNoPath;
  auto potential = [&](int c) -> float {
    if (c == start_idx) return 0.0f;
    return static_cast<float>(kGuideLambda * std::max(0.0, static_cast<double>(capped(c)) - D));
  };
  const size_t n = cost.size();
  dist_.assign(n, kInfF);
  closed_.assign(n, 0);
  thread_local BucketQueue open;
  open.Clear();
  dist_[goal_idx] = 0;
  const float h_goal = potential(goal_idx);
  if (!(h_goal < kGuideMax)) return Verdict::kUnguided;
  open.Push(goal_idx, BucketQueue::Bucket(h_goal));
  bool found = false;
  while (!open.Empty()) {
    const int c = open.Pop();
    if (closed_[c]) continue;
    closed_[c] = 1;
    ++last_pops_;
    const float d = dist_[c];
    if (!(d < kGuideMax)) return Verdict::kUnguided;
    if (c == start_idx) {
      found = true;
      break;
    }
    for (int k = 0; k < 8; ++k) {
      const int ni = c + off[k];
      const float nd = Through(d, k, ni, start_idx, cost.data(), weight);
      if (nd < dist_[ni]) {
        if (closed_[ni]) return Verdict::kUnguided;  // would break "final when popped"
        const float h = potential(ni);
        if (!(h < kGuideMax)) return Verdict::kUnguided;
        dist_[ni] = nd;
        // The queue must stay monotone and within its ring.
        if (!open.Push(ni, BucketQueue::Bucket(nd + h))) return Verdict::kUnguided;
      }
    }
  }
  if (!found) return Verdict::kNoPath;
  // PlanDijkstra's parents: the first cell, in its pop order (distance, then index), whose relaxation gave
  // a cell its final distance.
  path->clear();
  int v = start_idx;
  for (size_t guard = 0; guard <= n; ++guard) {
    path->push_back(g.CellCentre(v % PW - 1, v / PW - 1));
    if (v == goal_idx) {
      path->push_back(goal);
      return Verdict::kFound;
    }
    int best = -1;
    for (int k = 0; k < 8; ++k) {
      const int u = v + off[k];
      if (!closed_[u]) continue;
      // v is u's neighbour in the opposite direction, the same length away.
      if (Through(dist_[u], k, v, start_idx, cost.data(), weight) != dist_[v]) continue;
      if (best < 0 || dist_[u] < dist_[best] || (dist_[u] == dist_[best] && u < best)) best = u;
    }
    if (best < 0) break;
    v = best;
  }
  path->clear();
  return Verdict::kUnguided;
}

// BuildLocalMapsReference's seeds, with direct reads of the window costs (the local maps live inside the
// window, where Cost() is the window cost) and the inline cell formulae; SettleLocalMap runs the searches as
// far as the scores need. BFS distances do not depend on how far the search has gone when a cell is reached,
// so every distance read is the reference's.
void RosNavPolicy::SeedLocalMaps(const Vec2& pos) {
  const Costmap& cm = *costmap_;
  const int wn = cm.window_size(), x0 = cm.window_x0(), y0 = cm.window_y0();
  path_dist_.assign(static_cast<size_t>(wn) * wn, -1);
  goal_dist_.assign(static_cast<size_t>(wn) * wn, -1);
  queue_.clear();
  goal_queue_.clear();
  path_head_ = goal_head_ = 0;
  if (plan_.empty()) return;
  size_t nearest = 0;
  double best = 1e300;
  for (size_t i = 0; i < plan_.size(); ++i) {
    const double d = (plan_[i] - pos).squaredNorm();
    if (d < best) best = d, nearest = i;
  }
  const uint8_t* wc = cm.window_costs().data();
  int goal = -1;
  for (size_t i = nearest; i < plan_.size(); ++i) {
    const int lx = cm.CellXOf(plan_[i].x()) - x0, ly = cm.CellYOf(plan_[i].y()) - y0;
    if (lx < 0 || ly < 0 || lx >= wn || ly >= wn) break;
    const int idx = ly * wn + lx;
    goal = idx;
    if (path_dist_[idx] < 0 && wc[idx] < kInscribedCost) {
      path_dist_[idx] = 0;
      queue_.push_back(idx);
    }
  }
  if (goal >= 0 && wc[goal] < kInscribedCost) {
    goal_dist_[goal] = 0;
    goal_queue_.push_back(goal);
  }
}

void RosNavPolicy::SettleLocalMap(const std::vector<int>& cells, std::vector<int>* dist, std::vector<int>* queue,
                                  size_t* head) {
  const Costmap& cm = *costmap_;
  const int wn = cm.window_size();
  const uint8_t* wc = cm.window_costs().data();
  int* dd = dist->data();
  wanted_.resize(static_cast<size_t>(wn) * wn, 0);
  // A cell at or above the inscribed cost is never reached (seeds and visits both need less): -1 at once.
  wanted_cells_.clear();
  for (int c : cells) {
    if (c < 0 || dd[c] >= 0 || wc[c] >= kInscribedCost || wanted_[c]) continue;
    wanted_[c] = 1;
    wanted_cells_.push_back(c);
  }
  size_t pending = wanted_cells_.size();
  std::vector<int>& q = *queue;
  size_t h = *head;
  while (pending > 0 && h < q.size()) {
    const int c = q[h++];
    const int cx = c % wn, cy = c / wn;
    const int next = dd[c] + 1;
    auto visit = [&](int ni) {
      if (dd[ni] >= 0 || wc[ni] >= kInscribedCost) return;
      dd[ni] = next;
      q.push_back(ni);
      if (wanted_[ni]) --pending;
    };
    if (cx + 1 < wn) visit(c + 1);
    if (cx > 0) visit(c - 1);
    if (cy + 1 < wn) visit(c + wn);
    if (cy > 0) visit(c - wn);
  }
  *head = h;
  for (int c : wanted_cells_) wanted_[c] = 0;
}

void RosNavPolicy::BuildLocalMapsReference(const Vec2& pos) {
  const Costmap& cm = *costmap_;
  const layout::Grid& g = cm.grid();
  const int wn = cm.window_size(), x0 = cm.window_x0(), y0 = cm.window_y0();
  path_dist_.assign(static_cast<size_t>(wn) * wn, -1);
  goal_dist_.assign(static_cast<size_t>(wn) * wn, -1);
  if (plan_.empty()) return;
  // Prune the plan behind the robot: start from the plan point nearest to it (within the first stretch).
  size_t nearest = 0;
  double best = 1e300;
  for (size_t i = 0; i < plan_.size(); ++i) {
    const double d = (plan_[i] - pos).squaredNorm();
    if (d < best) best = d, nearest = i;
  }
  auto local = [&](const Vec2& p, int* lx, int* ly) {
    *lx = g.CellX(p.x()) - x0;
    *ly = g.CellY(p.y()) - y0;
    return *lx >= 0 && *ly >= 0 && *lx < wn && *ly < wn;
  };
  auto free_cell = [&](int lx, int ly) { return cm.Cost(lx + x0, ly + y0) < kInscribedCost; };
  auto bfs = [&](std::vector<int>& dist) {
    size_t head = 0;
    while (head < queue_.size()) {
      const int c = queue_[head++];
      const int cx = c % wn, cy = c / wn;
      const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
      for (int k = 0; k < 4; ++k) {
        const int nx = cx + dx[k], ny = cy + dy[k];
        if (nx < 0 || ny < 0 || nx >= wn || ny >= wn) continue;
        const int ni = ny * wn + nx;
        if (dist[ni] >= 0 || !free_cell(nx, ny)) continue;
        dist[ni] = dist[c] + 1;
        queue_.push_back(ni);
      }
    }
  };
  queue_.clear();
  int gx = -1, gy = -1;
  for (size_t i = nearest; i < plan_.size(); ++i) {
    int lx, ly;
    if (!local(plan_[i], &lx, &ly)) break;  // the plan leaves the local window
    gx = lx, gy = ly;
    const int idx = ly * wn + lx;
    if (path_dist_[idx] < 0 && free_cell(lx, ly)) {
      path_dist_[idx] = 0;
      queue_.push_back(idx);
    }
  }
  bfs(path_dist_);
  queue_.clear();
  if (gx >= 0 && free_cell(gx, gy)) {
    goal_dist_[gy * wn + gx] = 0;
    queue_.push_back(gy * wn + gx);
    bfs(goal_dist_);
  }
}

RosNavPolicy::DwaSamples RosNavPolicy::Samples(double v, double w, const env::RobotConfig& robot,
                                               double period) const {
  const double max_v = params_.max_vel_x > 0 ? params_.max_vel_x : robot.v_max;
  const double max_w = params_.max_rot_vel > 0 ? params_.max_rot_vel : robot.w_max;
  const double min_v = std::max(params_.min_vel_x, robot.v_min);
  const double v_lo = std::max(min_v, v - robot.accel_v * period), v_hi = std::min(max_v, v + robot.accel_v * period);
  const double w_lo = std::max(-max_w, w - robot.accel_w * period), w_hi = std::min(max_w, w + robot.accel_w * period);
  auto samples = [](double lo, double hi, int n) {
    std::vector<double> s;
    if (hi < lo) hi = lo;
    if (n == 1 || hi - lo < 1e-9) {
      s.push_back(0.5 * (lo + hi));
    } else {
      for (int i = 0; i < n; ++i) s.push_back(lo + (hi - lo) * i / (n - 1));
    }
    // base_local_planner's VelocityIterator adds zero when it lies in the range.
    if (lo < 0 && hi > 0) s.push_back(0.0);
    return s;
  };
  return {samples(v_lo, v_hi, params_.vx_samples), samples(w_lo, w_hi, params_.vth_samples)};
}

namespace {
// One DWA rollout at constant (sv, sw) from (pos, heading), one step per sim_granularity of its path and per
// angular_sim_granularity of its turn: false for standing still (no trajectory) and when a step ends in an
// inscribed or lethal cell; else its end pose and the largest cell cost along it. kFast: the costmap's inline
// cost reads (the same values).
template <bool kFast>
bool SimulateRollout(const Costmap& cm, const RosNavParams& params, const Vec2& pos, double heading, double sv,
                     double sw, Vec2* end, double* end_heading, int* obstacle) {
  if (std::abs(sv) < 1e-3 && std::abs(sw) < 1e-3) return false;
  const int steps = std::max(1, static_cast<int>(std::ceil(std::max(std::abs(sv) * params.sim_time / params.sim_granularity,
                                                                    std::abs(sw) * params.sim_time / params.angular_sim_granularity))));
  const double dt = params.sim_time / steps;
  Vec2 p = pos;
  double th = heading;
  int worst = 0;
  for (int k = 1; k <= steps; ++k) {
    p += sv * dt * Vec2(std::cos(th), std::sin(th));
    th += sw * dt;
    const uint8_t c = kFast ? cm.FastCostAt(p) : cm.CostAt(p);
    if (c >= kInscribedCost) return false;
    worst = std::max<int>(worst, c);
  }
  *end = p;
  *end_heading = th;
  *obstacle = worst;
  return true;
}
}  // namespace

DwaResult RosNavPolicy::DwaReference(const Vec2& pos, double heading, double v, double w,
                                     const env::RobotConfig& robot, double period) {
  const Costmap& cm = *costmap_;
  const layout::Grid& g = cm.grid();
  const int wn = cm.window_size(), x0 = cm.window_x0(), y0 = cm.window_y0();
  const double res = g.resolution;
  const DwaSamples samples = Samples(v, w, robot, period);
  const double pdist = res * params_.path_distance_bias, gdist = res * params_.goal_distance_bias;
  // DWAPlanner drops the alignment terms close to the goal.
  const double fpd = params_.forward_point_distance;
  const bool align = (goal_ - pos).squaredNorm() > fpd * fpd;
  auto local_dist = [&](const std::vector<int>& map, const Vec2& p) {
    const int lx = g.CellX(p.x()) - x0, ly = g.CellY(p.y()) - y0;
    if (lx < 0 || ly < 0 || lx >= wn || ly >= wn) return -1;
    return map[static_cast<size_t>(ly) * wn + lx];
  };
  DwaResult best;
  best.cost = std::numeric_limits<double>::infinity();
  for (double sv : samples.vs) {
    for (double sw : samples.ws) {
      Vec2 p;
      double th;
      int obstacle;
      if (!SimulateRollout<false>(cm, params_, pos, heading, sv, sw, &p, &th, &obstacle)) continue;
      const int pd = local_dist(path_dist_, p), gd = local_dist(goal_dist_, p);
      if (pd < 0 || gd < 0) continue;  // off the local map or unreachable from the path / local goal
      double cost = pdist * pd + gdist * gd + params_.occdist_scale * obstacle;
      if (align) {
        const Vec2 f = p + fpd * Vec2(std::cos(th), std::sin(th));
        const int pf = local_dist(path_dist_, f), gf = local_dist(goal_dist_, f);
        cost += pdist * (pf >= 0 ? pf : pd) + gdist * (gf >= 0 ? gf : gd);
      }
      ++best.admissible;
      if (cost < best.cost) {
        best.cost = cost;
        best.v = sv;
        best.w = sw;
        best.valid = true;
      }
    }
  }
  if (!best.valid) best.v = best.w = 0.0;
  return best;
}

DwaResult RosNavPolicy::DwaFast(const Vec2& pos, double heading, double v, double w, const env::RobotConfig& robot,
                                double period) {
  const Costmap& cm = *costmap_;
  const int wn = cm.window_size(), x0 = cm.window_x0(), y0 = cm.window_y0();
  const double res = cm.grid().resolution;
  const DwaSamples samples = Samples(v, w, robot, period);
  const double pdist = res * params_.path_distance_bias, gdist = res * params_.goal_distance_bias;
  const double fpd = params_.forward_point_distance;
  const bool align = (goal_ - pos).squaredNorm() > fpd * fpd;
  auto local_cell = [&](const Vec2& p) {
    const int lx = cm.CellXOf(p.x()) - x0, ly = cm.CellYOf(p.y()) - y0;
    return lx < 0 || ly < 0 || lx >= wn || ly >= wn ? -1 : ly * wn + lx;
  };
  // The rollouts, in the reference's order; those that stay clear of inscribed cells are kept.
  rollouts_.clear();
  for (double sv : samples.vs) {
    for (double sw : samples.ws) {
      Vec2 p;
      double th;
      int obstacle;
      if (!SimulateRollout<true>(cm, params_, pos, heading, sv, sw, &p, &th, &obstacle)) continue;
      const int forward = align ? local_cell(p + fpd * Vec2(std::cos(th), std::sin(th))) : -1;
      rollouts_.push_back({sv, sw, obstacle, local_cell(p), forward});
    }
  }
  // The cells the scores read, then the local maps' searches as far as they reach them.
  reads_.clear();
  for (const Rollout& r : rollouts_) {
    reads_.push_back(r.end);
    reads_.push_back(r.forward);
  }
  SettleLocalMap(reads_, &path_dist_, &queue_, &path_head_);
  SettleLocalMap(reads_, &goal_dist_, &goal_queue_, &goal_head_);
  DwaResult best;
  best.cost = std::numeric_limits<double>::infinity();
  for (const Rollout& r : rollouts_) {
    if (r.end < 0) continue;  // off the local map
    const int pd = path_dist_[r.end], gd = goal_dist_[r.end];
    if (pd < 0 || gd < 0) continue;  // unreachable from the path / local goal
    double cost = pdist * pd + gdist * gd + params_.occdist_scale * r.obstacle;
    if (align) {
      const int pf = r.forward >= 0 ? path_dist_[r.forward] : -1, gf = r.forward >= 0 ? goal_dist_[r.forward] : -1;
      cost += pdist * (pf >= 0 ? pf : pd) + gdist * (gf >= 0 ? gf : gd);
    }
    ++best.admissible;
    if (cost < best.cost) {
      best.cost = cost;
      best.v = r.v;
      best.w = r.w;
      best.valid = true;
    }
  }
  if (!best.valid) best.v = best.w = 0.0;
  return best;
}

env::Action RosNavPolicy::Act(const env::NavEnv& env) {
  if (!costmap_ || layout_ != &env.Layout()) BeginEpisode(env);
  const env::EnvConfig& config = env.Config();
  const Vec2 pos = env.RobotPosition();
  const double heading = env.RobotHeading();
  goal_ = env.Goal();
  if (params_.reference) {
    costmap_->UpdateFromScanReference(pos, heading, env.LidarRanges(), config.lidar.fov, config.lidar.range_max);
    costmap_->UpdateWindowReference(pos);
  } else {
    costmap_->UpdateFromScan(pos, heading, env.LidarRanges(), config.lidar.fov, config.lidar.range_max);
    costmap_->UpdateWindow(pos);
  }
  const double period = params_.control_period > 0 ? params_.control_period : config.dt;
  env::Action stop{0.0, 0.0};
  const double now = time_;
  time_ += config.dt;
  if (aborted_) return stop;
  if (plan_.empty() || now - last_plan_time_ >= 1.0 / params_.planner_frequency - 1e-9) {
    last_plan_time_ = now;
    std::vector<Vec2> path;
    bool ok;
    if (params_.reference) {
      ok = PlanDijkstraReference(*costmap_, pos, goal_, params_.neutral_cost, params_.cost_factor, &path);
    } else {
      GuidedDijkstra::Verdict v = GuidedDijkstra::Verdict::kUnguided;
      if (params_.guided_search) {
        v = guided_.Plan(*costmap_, pos, goal_, params_.neutral_cost, params_.cost_factor, &path);
      }
      ok = v == GuidedDijkstra::Verdict::kUnguided
               ? PlanDijkstra(*costmap_, pos, goal_, params_.neutral_cost, params_.cost_factor, &path)
               : v == GuidedDijkstra::Verdict::kFound;
    }
    if (ok) {
      plan_ = std::move(path);
      last_plan_ok_time_ = now;
    } else if (plan_.empty() && now - last_plan_ok_time_ > params_.planner_patience) {
      aborted_ = true;  // planner_patience spent without any plan, and no recovery behaviours
      return stop;
    }
  }
  if (plan_.empty()) return stop;
  if (params_.reference) {
    BuildLocalMapsReference(pos);
    last_ = DwaReference(pos, heading, env.RobotV(), env.RobotW(), config.robot, period);
  } else {
    SeedLocalMaps(pos);
    last_ = DwaFast(pos, heading, env.RobotV(), env.RobotW(), config.robot, period);
  }
  if (last_.valid) {
    last_valid_time_ = now;
    return {last_.v, last_.w};
  }
  if (now - last_valid_time_ > params_.controller_patience) aborted_ = true;  // no recovery: the goal is aborted
  return stop;
}

}  // namespace socnav::baselines
