#include "core/ped/orca.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <limits>
#include <string>

#include <Eigen/Geometry>

namespace socnav::ped {

using geom::Cross;
using geom::Vec2;

Status OrcaParams::Validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
  auto error = [](const char* field, const char* range, double value) {
    return Status::Error(std::string(field) + " must be " + range + ", got " + std::to_string(value));
  };
  if (!positive(neighbor_dist)) return error("neighbor_dist", "> 0", neighbor_dist);
  if (max_neighbors <= 0) return error("max_neighbors", "> 0", max_neighbors);
  if (!positive(time_horizon)) return error("time_horizon", "> 0", time_horizon);
  if (!positive(time_horizon_obst)) return error("time_horizon_obst", "> 0", time_horizon_obst);
  if (!(unsteered_responsibility >= 0.5 && unsteered_responsibility <= 1.0)) {
    return error("unsteered_responsibility", "in [0.5, 1]", unsteered_responsibility);
  }
  if (!(keep_right >= 0.0 && keep_right <= 0.2)) return error("keep_right", "in [0, 0.2]", keep_right);
  return Status::Ok();
}

OrcaObstacles::OrcaObstacles(const std::vector<geom::Polygon>& polygons) : OrcaObstacles(polygons, false) {}

OrcaObstacles::OrcaObstacles(const std::vector<geom::Polygon>& polygons, bool as_given) {
  constexpr double kMergeDist = 1e-9;  // m: vertices closer than this are one vertex
  geom::Polygon loop;
  for (const geom::Polygon& poly : polygons) {
    loop.clear();
    for (const Vec2& p : poly) {
      if (!p.allFinite()) continue;
      if (loop.empty() || (p - loop.back()).norm() > kMergeDist) loop.push_back(p);
    }
    while (loop.size() > 1 && (loop.back() - loop.front()).norm() <= kMergeDist) loop.pop_back();
    if (loop.size() < 2) {
      ++num_dropped_;
      continue;
    }
    if (!as_given && loop.size() > 2 && geom::SignedArea(loop) < 0.0) std::reverse(loop.begin(), loop.end());

    const int first = static_cast<int>(vertices_.size());
    const int n = static_cast<int>(loop.size());
    for (int k = 0; k < n; ++k) {
      const Vec2& here = loop[k];
      const Vec2& after = loop[(k + 1) % n];
      const Vec2& before = loop[(k + n - 1) % n];
      Vertex v;
      v.point = here;
      v.length = (after - here).norm();
      v.unit_dir = (after - here) / v.length;
      v.next = first + (k + 1) % n;
      v.prev = first + (k + n - 1) % n;
      // A thin wall's two ends are both convex: the wall can be passed round either end.
      v.convex = n == 2 || Cross(here - before, after - here) >= 0.0;
      vertices_.push_back(v);
    }
  }
  BuildIndex();
}

void OrcaObstacles::BuildIndex() {
  cell_bits_.clear();
  nx_ = ny_ = words_ = 0;
  if (vertices_.empty()) return;
  Eigen::AlignedBox2d box;
  for (const Vertex& v : vertices_) box.extend(v.point);
  // 2 m cells: an agent's obstacle range (time_horizon_obst * max_speed + radius, 4.3 m by default) then
  // spans about 5 x 5 cells, one OR of words_ words each (1 m cells cost more in ORs than they save in edge
  // tests on WALLS-H). Coarser on large maps, so that the sets stay
  // within 2^22 words (32 MiB).
  words_ = static_cast<int>((vertices_.size() + 63) / 64);
  const Vec2 extent = box.max() - box.min();
  cell_ = 2.0;
  for (;; cell_ *= 1.5) {
    nx_ = static_cast<int>(std::floor(extent.x() / cell_)) + 1;
    ny_ = static_cast<int>(std::floor(extent.y() / cell_)) + 1;
    if (static_cast<double>(nx_) * ny_ * words_ <= double(1 << 22)) break;
  }
  grid_origin_ = box.min();
  cell_bits_.assign(static_cast<size_t>(nx_) * ny_ * words_, 0);
  auto cell_range = [&](double lo, double hi, int n, int* a, int* b) {
    *a = std::clamp(static_cast<int>(std::floor(lo / cell_)), 0, n - 1);
    *b = std::clamp(static_cast<int>(std::floor(hi / cell_)), 0, n - 1);
  };
  for (int i = 0; i < static_cast<int>(vertices_.size()); ++i) {
    const Vec2& p = vertices_[i].point;
    const Vec2& q = vertices_[vertices_[i].next].point;
    int x0, x1, y0, y1;
    cell_range(std::min(p.x(), q.x()) - grid_origin_.x(), std::max(p.x(), q.x()) - grid_origin_.x(), nx_, &x0, &x1);
    cell_range(std::min(p.y(), q.y()) - grid_origin_.y(), std::max(p.y(), q.y()) - grid_origin_.y(), ny_, &y0, &y1);
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        cell_bits_[(static_cast<size_t>(y) * nx_ + x) * words_ + i / 64] |= uint64_t{1} << (i % 64);
  }
}

void OrcaObstacles::PrepareRange(double range) {
  list_range_ = -1.0;
  list_start_.clear();
  list_edges_.clear();
  facing_start_.clear();
  facing_edges_.clear();
  if (vertices_.empty() || !(range > 0.0) || !std::isfinite(range)) return;
  Eigen::AlignedBox2d box;
  for (const Vertex& v : vertices_) box.extend(v.point);
  // Agents farther than `range` from every edge need no edges; the grid covers the rest.
  list_origin_ = box.min() - Vec2(range, range);
  const Vec2 extent = box.max() - box.min() + Vec2(2 * range, 2 * range);
  list_cell_ = 0.5;
  list_nx_ = static_cast<int>(std::floor(extent.x() / list_cell_)) + 1;
  list_ny_ = static_cast<int>(std::floor(extent.y() / list_cell_)) + 1;
  constexpr size_t kMaxEntries = size_t{1} << 22;
  if (static_cast<double>(list_nx_) * list_ny_ > double(kMaxEntries)) return;
  // An edge belongs to a cell when its distance to the cell's square is within range (+ a hair for rounding):
  // zero when the edge crosses the square, else the least of its ends' distances to the square and the
  // square's corners' distances to the edge.
  const double reach = range + 1e-6;
  std::vector<int> start(static_cast<size_t>(list_nx_) * list_ny_ + 1, 0);
  std::vector<int> facing_start(start.size(), 0);
  std::vector<int> edges, facing, candidates;
  std::vector<std::pair<double, int>> by_distance;  // a cell's facing edges by distance from its centre
  for (int y = 0; y < list_ny_; ++y) {
    for (int x = 0; x < list_nx_; ++x) {
      const Vec2 lo = list_origin_ + Vec2(x * list_cell_, y * list_cell_);
      const Vec2 hi = lo + Vec2(list_cell_, list_cell_);
      const Vec2 corners[4] = {lo, Vec2(hi.x(), lo.y()), hi, Vec2(lo.x(), hi.y())};
      // The bit sets' superset for the disc round the cell's centre that holds the whole square's reach.
      EdgesNear(0.5 * (lo + hi), reach + 0.5 * std::sqrt(2.0) * list_cell_, &candidates);
      for (const int i : candidates) {
        const Vec2& p = vertices_[i].point;
        const Vec2& q = vertices_[vertices_[i].next].point;
        auto to_box = [&](const Vec2& v) {
          const Vec2 d = (lo - v).cwiseMax(v - hi).cwiseMax(Vec2::Zero());
          return d.norm();
        };
        double d = std::min(to_box(p), to_box(q));
        for (int k = 0; k < 4 && d > 0.0; ++k) {
          d = std::min(d, geom::DistanceToSegment(corners[k], p, q));
          if (geom::SegmentsIntersect(p, q, corners[k], corners[(k + 1) % 4])) d = 0.0;
        }
        if (d > reach) continue;
        edges.push_back(i);
        // The signed distance to the edge's line is affine in the position, so its least value over the
        // square is at a corner: all corners beyond 1e-9 m inside means no point of the cell (nor one a
        // rounding away from it) is on the outer side.
        const Vertex& v = vertices_[i];
        bool faces = false;
        for (int k = 0; k < 4 && !faces; ++k) faces = Cross(v.unit_dir, corners[k] - v.point) < 1e-9;
        if (faces) facing.push_back(i);
      }
      // The cell's facing edges nearest its centre first: ORCA sorts a query's edges by distance, and from
      // any point of the cell it then finds them almost in order already.
      const Vec2 centre = 0.5 * (lo + hi);
      const size_t first = facing_start[static_cast<size_t>(y) * list_nx_ + x];
      by_distance.clear();
      for (size_t k = first; k < facing.size(); ++k) {
        const Vertex& v = vertices_[facing[k]];
        by_distance.push_back({geom::DistanceToSegment(centre, v.point, vertices_[v.next].point), facing[k]});
      }
      std::sort(by_distance.begin(), by_distance.end());
      for (size_t k = first; k < facing.size(); ++k) facing[k] = by_distance[k - first].second;
      start[static_cast<size_t>(y) * list_nx_ + x + 1] = static_cast<int>(edges.size());
      facing_start[static_cast<size_t>(y) * list_nx_ + x + 1] = static_cast<int>(facing.size());
      if (edges.size() > kMaxEntries) return;
    }
  }
  list_start_ = std::move(start);
  list_edges_ = std::move(edges);
  facing_start_ = std::move(facing_start);
  facing_edges_ = std::move(facing);
  list_range_ = range;
}

long OrcaObstacles::ListCell(const Vec2& pos) const {
  const int cx = static_cast<int>(std::floor((pos.x() - list_origin_.x()) / list_cell_));
  const int cy = static_cast<int>(std::floor((pos.y() - list_origin_.y()) / list_cell_));
  if (cx < 0 || cy < 0 || cx >= list_nx_ || cy >= list_ny_) return -1;
  return static_cast<long>(cy) * list_nx_ + cx;
}

OrcaObstacles::EdgeSpan OrcaObstacles::FacingEdgesNear(const Vec2& pos, double range,
                                                       std::vector<int>* scratch) const {
  if (indexed_ && nx_ != 0 && pos.allFinite() && range <= list_range_) {
    const long c = ListCell(pos);
    if (c < 0) return {nullptr, nullptr};
    const int* at = facing_edges_.data();
    return {at + facing_start_[c], at + facing_start_[c + 1]};
  }
  EdgesNear(pos, range, scratch);
  return {scratch->data(), scratch->data() + scratch->size()};
}

void OrcaObstacles::EdgesNear(const Vec2& pos, double range, std::vector<int>* out) const {
  out->clear();
  const int n = static_cast<int>(vertices_.size());
  if (!indexed_ || nx_ == 0 || !pos.allFinite() || !std::isfinite(range)) {
    for (int i = 0; i < n; ++i) out->push_back(i);
    return;
  }
  if (range <= list_range_) {
    if (const long c = ListCell(pos); c >= 0) {
      out->assign(list_edges_.begin() + list_start_[c], list_edges_.begin() + list_start_[c + 1]);
      return;
    }
    // Outside the lists' grid: farther than list_range_ from every edge.
    return;
  }
  // The cells the square pos +- range overlaps (with a hair's margin against rounding); nothing when it
  // misses the grid (every edge lies inside).
  range += 1e-6;
  const double x_lo = (pos.x() - range - grid_origin_.x()) / cell_, x_hi = (pos.x() + range - grid_origin_.x()) / cell_;
  const double y_lo = (pos.y() - range - grid_origin_.y()) / cell_, y_hi = (pos.y() + range - grid_origin_.y()) / cell_;
  if (x_hi < 0.0 || y_hi < 0.0 || x_lo >= nx_ || y_lo >= ny_) return;
  const int x0 = std::max(0, static_cast<int>(std::floor(x_lo))), x1 = std::min(nx_ - 1, static_cast<int>(std::floor(x_hi)));
  const int y0 = std::max(0, static_cast<int>(std::floor(y_lo))), y1 = std::min(ny_ - 1, static_cast<int>(std::floor(y_hi)));
  constexpr int kStackWords = 16;
  uint64_t stack[kStackWords];
  std::vector<uint64_t> heap;
  uint64_t* acc = stack;
  if (words_ > kStackWords) {
    heap.assign(words_, 0);
    acc = heap.data();
  } else {
    std::fill(stack, stack + words_, 0);
  }
  for (int y = y0; y <= y1; ++y) {
    const uint64_t* row = cell_bits_.data() + static_cast<size_t>(y) * nx_ * words_;
    for (int x = x0; x <= x1; ++x) {
      const uint64_t* cell = row + static_cast<size_t>(x) * words_;
      for (int w = 0; w < words_; ++w) acc[w] |= cell[w];
    }
  }
  for (int w = 0; w < words_; ++w) {
    for (uint64_t bits = acc[w]; bits; bits &= bits - 1) out->push_back(w * 64 + __builtin_ctzll(bits));
  }
}

namespace {

constexpr double kEps = 1e-9;
constexpr double kInf = std::numeric_limits<double>::infinity();

// A directed line; the permitted half-plane is on its left (Cross(dir, v - point) >= 0).
struct Line {
  Vec2 point;
  Vec2 dir;  // unit
};

struct AgentNeighbor {
  double dist_sq;
  int index;
};

struct EdgeNeighbor {
  double dist_sq;
  int vertex;
};

struct Scratch {
  std::vector<Line> lines;
  std::vector<Line> projected;
  std::vector<AgentNeighbor> agents;
  std::vector<AgentNeighbor> hard_agents, soft_agents;  // with unsteered_hard
  std::vector<EdgeNeighbor> edges;
  std::vector<int> candidates;
};

Scratch& ThreadScratch() {
  thread_local Scratch scratch;
  return scratch;
}

// v / |v|, or `fallback` when v is too short to have a direction.
Vec2 UnitOr(const Vec2& v, const Vec2& fallback) {
  const double n = v.norm();
  return n > 1e-12 ? Vec2(v / n) : fallback;
}

// Unit direction of the tangent from the origin to the circle of radius r at `rel` (|rel|^2 = dist_sq > r^2,
// leg = sqrt(dist_sq - r^2)), passing the circle on its left (counter-clockwise of rel) or its right.
Vec2 LeftTangent(const Vec2& rel, double r, double leg, double dist_sq) {
  return Vec2(rel.x() * leg - rel.y() * r, rel.x() * r + rel.y() * leg) / dist_sq;
}
Vec2 RightTangent(const Vec2& rel, double r, double leg, double dist_sq) {
  return Vec2(rel.x() * leg + rel.y() * r, -rel.x() * r + rel.y() * leg) / dist_sq;
}

// Left normal (the permitted side) of a unit direction.
Vec2 LeftNormal(const Vec2& d) { return Vec2(-d.y(), d.x()); }

// -1, 0 or 1 as agent p's state sorts before, with or after q's (position, velocity, radius).
int CompareState(const OrcaAgent& p, const OrcaAgent& q) {
  const double pk[] = {p.position.x(), p.position.y(), p.velocity.x(), p.velocity.y(), p.radius};
  const double qk[] = {q.position.x(), q.position.y(), q.velocity.x(), q.velocity.y(), q.radius};
  for (int k = 0; k < 5; ++k) {
    if (pk[k] != qk[k]) return pk[k] < qk[k] ? -1 : 1;
  }
  return 0;
}

// Whether `a` comes before `b` in a steered agent's neighbour list: nearer first, ties broken by the agents'
// own state so that the list does not depend on the order of the input.
bool NeighborBefore(const AgentNeighbor& a, const AgentNeighbor& b, const std::vector<OrcaAgent>& agents) {
  if (a.dist_sq != b.dist_sq) return a.dist_sq < b.dist_sq;
  // Identical agents give identical half-planes: their order does not matter.
  return CompareState(agents[a.index], agents[b.index]) < 0;
}

// Up to max_neighbors other agents strictly within neighbor_dist of agents[self], nearest first. Every agent
// within range is written down without a branch on the (unpredictable) range test, then sorted stably and
// cut at max_neighbors: the list an insertion that drops the last beyond the cap would keep.
void FindAgentNeighbors(const std::vector<OrcaAgent>& agents, int self, const OrcaParams& params,
                        std::vector<AgentNeighbor>* out) {
  out->clear();
  if (params.max_neighbors <= 0) return;  // invalid (Validate refuses it); no neighbour rather than a bad read
  const size_t cap = static_cast<size_t>(params.max_neighbors);
  const double range_sq = params.neighbor_dist * params.neighbor_dist;
  const Vec2& pos = agents[self].position;
  const int n = static_cast<int>(agents.size());
  out->resize(n);
  AgentNeighbor* list = out->data();
  size_t k = 0;
  for (int j = 0; j < n; ++j) {
    const double dist_sq = (agents[j].position - pos).squaredNorm();
    list[k] = {dist_sq, j};
    k += (j != self) & (dist_sq < range_sq);
  }
  for (size_t a = 1; a < k; ++a) {
    const AgentNeighbor cand = list[a];
    size_t b = a;
    while (b > 0 && NeighborBefore(cand, list[b - 1], agents)) {
      list[b] = list[b - 1];
      --b;
    }
    list[b] = cand;
  }
  out->resize(std::min(k, cap));
}

// The obstacle edges within `range` of pos whose outer (right) side faces pos, nearest first (ties by index):
// the index's candidates give the same list, entry for entry, as a scan of all edges.
void FindEdgeNeighbors(const OrcaObstacles& obstacles, const Vec2& pos, double range,
                       std::vector<int>* candidates, std::vector<EdgeNeighbor>* out) {
  out->clear();
  const double range_sq = range * range;
  const auto& verts = obstacles.vertices();
  for (const int i : obstacles.FacingEdgesNear(pos, range, candidates)) {
    const OrcaObstacles::Vertex& v = verts[i];
    const Vec2 rel = pos - v.point;
    const double side = Cross(v.unit_dir, rel);  // signed distance to the edge's line, > 0 inside
    if (side >= 0.0 || side * side >= range_sq) continue;
    const double along = std::clamp(rel.dot(v.unit_dir), 0.0, v.length);
    const double dist_sq = (rel - along * v.unit_dir).squaredNorm();
    if (dist_sq >= range_sq) continue;
    // Inserted in (distance, index) order, the one order whatever the candidates' set and their order (the
    // per-cell lists give them nearly sorted, so the insertion seldom moves anything).
    out->push_back({dist_sq, i});
    auto at = out->end() - 1;
    auto after = [&](const EdgeNeighbor& e) { return e.dist_sq > dist_sq || (e.dist_sq == dist_sq && e.vertex > i); };
    while (at != out->begin() && after(*(at - 1))) {
      *at = *(at - 1);
      --at;
    }
    *at = {dist_sq, i};
  }
}

// Half-planes of the velocities that keep agent `a` clear of the given edges for time_horizon_obst.
void AddObstacleLines(const OrcaAgent& a, const OrcaObstacles& obstacles,
                      const std::vector<EdgeNeighbor>& edges, double time_horizon_obst,
                      std::vector<Line>* lines) {
  using Vertex = OrcaObstacles::Vertex;
  const auto& verts = obstacles.vertices();
  const double inv_tau = 1.0 / time_horizon_obst;
  const double r = a.radius;
  const double r_sq = r * r;
  const Vec2& vel = a.velocity;

  for (const EdgeNeighbor& en : edges) {
    const Vertex* v1 = &verts[en.vertex];
    const Vertex* v2 = &verts[v1->next];
    const Vec2 rel1 = v1->point - a.position;
    const Vec2 rel2 = v2->point - a.position;

    // Skip the edge when both its end discs already lie beyond a half-plane of a nearer edge: its velocity
    // obstacle is then already excluded. Every line is tested (no early exit, the two tests combined without
    // a branch): the outcome is as good as random to a branch predictor, which cost more than the arithmetic.
    bool covered = false;
    for (const Line& line : *lines) {
      covered |= (Cross(inv_tau * rel1 - line.point, line.dir) - inv_tau * r >= -kEps) &
                 (Cross(inv_tau * rel2 - line.point, line.dir) - inv_tau * r >= -kEps);
    }
    if (covered) continue;

    const double d1_sq = rel1.squaredNorm();
    const double d2_sq = rel2.squaredNorm();
    const Vec2 edge = v2->point - v1->point;
    const double s = -rel1.dot(edge) / edge.squaredNorm();  // closest point of the edge's line, 0 at v1
    const double line_d_sq = (-rel1 - s * edge).squaredNorm();

    // Already touching: forbid any velocity towards the touched vertex or edge.
    if (s < 0.0 && d1_sq <= r_sq) {
      if (v1->convex) lines->push_back({Vec2::Zero(), UnitOr(LeftNormal(rel1), -v1->unit_dir)});
      continue;
    }
    if (s > 1.0 && d2_sq <= r_sq) {
      // A concave v2, or one the agent is behind, is handled by the next edge.
      if (v2->convex && Cross(rel2, v2->unit_dir) >= 0.0) {
        lines->push_back({Vec2::Zero(), UnitOr(LeftNormal(rel2), -v1->unit_dir)});
      }
      continue;
    }
    if (s >= 0.0 && s <= 1.0 && line_d_sq <= r_sq) {
      lines->push_back({Vec2::Zero(), -v1->unit_dir});
      continue;
    }

    // Not touching: the velocity obstacle is bounded by two legs (tangents from the agent) and, nearer, the
    // edge scaled by 1/tau with its end discs. Seen end-on, only one vertex matters.
    Vec2 left_leg, right_leg;
    if (s < 0.0 && line_d_sq <= r_sq) {
      if (!v1->convex) continue;  // the neighbouring edge takes care of it
      v2 = v1;
      const double leg = std::sqrt(d1_sq - r_sq);
      left_leg = LeftTangent(rel1, r, leg, d1_sq);
      right_leg = RightTangent(rel1, r, leg, d1_sq);
    } else if (s > 1.0 && line_d_sq <= r_sq) {
      if (!v2->convex) continue;
      v1 = v2;
      const double leg = std::sqrt(d2_sq - r_sq);
      left_leg = LeftTangent(rel2, r, leg, d2_sq);
      right_leg = RightTangent(rel2, r, leg, d2_sq);
    } else {
      if (v1->convex) {
        left_leg = LeftTangent(rel1, r, std::sqrt(d1_sq - r_sq), d1_sq);
      } else {
        left_leg = -v1->unit_dir;  // a concave corner: the leg runs along the previous edge
      }
      if (v2->convex) {
        right_leg = RightTangent(rel2, r, std::sqrt(d2_sq - r_sq), d2_sq);
      } else {
        right_leg = v1->unit_dir;
      }
    }

    // A leg that points into the neighbouring edge of a convex corner is replaced by that edge, and marked
    // foreign: the neighbouring edge contributes that boundary itself.
    const Vertex& left_nbr = verts[v1->prev];
    bool left_foreign = false;
    bool right_foreign = false;
    if (v1->convex && Cross(left_leg, -left_nbr.unit_dir) >= 0.0) {
      left_leg = -left_nbr.unit_dir;
      left_foreign = true;
    }
    if (v2->convex && Cross(right_leg, v2->unit_dir) <= 0.0) {
      right_leg = v2->unit_dir;
      right_foreign = true;
    }

    const Vec2 left_cut = inv_tau * (v1->point - a.position);
    const Vec2 right_cut = inv_tau * (v2->point - a.position);
    const Vec2 cut = right_cut - left_cut;
    const bool single = v1 == v2;
    const double t = single ? 0.5 : (vel - left_cut).dot(cut) / cut.squaredNorm();
    const double t_left = (vel - left_cut).dot(left_leg);
    const double t_right = (vel - right_cut).dot(right_leg);

    // The boundary point nearest the current velocity decides the half-plane: an end disc of the cut-off,
    // the cut-off segment, or a leg.
    if ((t < 0.0 && t_left < 0.0) || (single && t_left < 0.0 && t_right < 0.0)) {
      const Vec2 w = UnitOr(vel - left_cut, -LeftNormal(v1->unit_dir));
      lines->push_back({left_cut + r * inv_tau * w, Vec2(w.y(), -w.x())});
      continue;
    }
    if (t > 1.0 && t_right < 0.0) {
      const Vec2 w = UnitOr(vel - right_cut, -LeftNormal(v1->unit_dir));
      lines->push_back({right_cut + r * inv_tau * w, Vec2(w.y(), -w.x())});
      continue;
    }
    const double dsq_cut = (t < 0.0 || t > 1.0 || single) ? kInf : (vel - (left_cut + t * cut)).squaredNorm();
    const double dsq_left = t_left < 0.0 ? kInf : (vel - (left_cut + t_left * left_leg)).squaredNorm();
    const double dsq_right = t_right < 0.0 ? kInf : (vel - (right_cut + t_right * right_leg)).squaredNorm();
    if (dsq_cut <= dsq_left && dsq_cut <= dsq_right) {
      const Vec2 dir = -v1->unit_dir;
      lines->push_back({left_cut + r * inv_tau * LeftNormal(dir), dir});
    } else if (dsq_left <= dsq_right) {
      if (left_foreign) continue;
      lines->push_back({left_cut + r * inv_tau * LeftNormal(left_leg), left_leg});
    } else {
      if (right_foreign) continue;
      const Vec2 dir = -right_leg;
      lines->push_back({right_cut + r * inv_tau * LeftNormal(dir), dir});
    }
  }
}

// Half-planes of the velocities that keep agent `a` clear of its neighbours for time_horizon, each taking
// its share of the avoidance (all of it within dt when they already overlap).
void AddAgentLines(int self, const std::vector<OrcaAgent>& agents, const std::vector<AgentNeighbor>& neighbors,
                   const OrcaParams& params, double dt, std::vector<Line>* lines) {
  const OrcaAgent& a = agents[self];
  const double inv_tau = 1.0 / params.time_horizon;
  for (const AgentNeighbor& nb : neighbors) {
    const OrcaAgent& b = agents[nb.index];
    const Vec2 rel_pos = b.position - a.position;
    const Vec2 rel_vel = a.velocity - b.velocity;
    const double dist_sq = nb.dist_sq;
    const double rr = a.radius + b.radius;
    const double rr_sq = rr * rr;

    Line line;
    Vec2 u;  // smallest change of relative velocity that leaves the velocity obstacle
    if (dist_sq > rr_sq) {
      const Vec2 w = rel_vel - inv_tau * rel_pos;  // from the cut-off disc's centre
      const double w_len_sq = w.squaredNorm();
      const double dot = w.dot(rel_pos);
      if (dot < 0.0 && dot * dot > rr_sq * w_len_sq) {
        // Nearest boundary point is on the cut-off disc.
        const double w_len = std::sqrt(w_len_sq);
        const Vec2 unit_w = w / w_len;
        line.dir = Vec2(unit_w.y(), -unit_w.x());
        u = (rr * inv_tau - w_len) * unit_w;
      } else {
        // Nearest boundary point is on a leg.
        const double leg = std::sqrt(dist_sq - rr_sq);
        if (Cross(rel_pos, w) > 0.0) {
          line.dir = LeftTangent(rel_pos, rr, leg, dist_sq);
        } else {
          line.dir = -RightTangent(rel_pos, rr, leg, dist_sq);
        }
        u = rel_vel.dot(line.dir) * line.dir - rel_vel;
      }
    } else {
      // Overlapping: leave the disc of relative positions within one step.
      const double inv_dt = 1.0 / dt;
      const Vec2 w = rel_vel - inv_dt * rel_pos;
      const double w_len = w.norm();
      // Coincident agents with equal velocities have no direction to separate in: the pair is pushed apart
      // along the x axis, each its own way (the one whose state sorts first, or the lower index for
      // identical agents, towards +x), so that both half-planes together separate them.
      Vec2 unit_w(1.0, 0.0);
      if (w_len > 1e-12) {
        unit_w = w / w_len;
      } else {
        const int order = CompareState(a, b);
        if (order > 0 || (order == 0 && self > nb.index)) unit_w = Vec2(-1.0, 0.0);
      }
      line.dir = Vec2(unit_w.y(), -unit_w.x());
      u = (rr * inv_dt - w_len) * unit_w;
    }
    const double share = b.steered ? 0.5 : params.unsteered_responsibility;
    line.point = a.velocity + share * u;
    lines->push_back(line);
  }
}

// Optimises along lines[k] within the disc of `radius` and the half-planes lines[0..k). Returns false when
// that is infeasible (result untouched).
bool SolveOnLine(const std::vector<Line>& lines, size_t k, double radius, const Vec2& opt, bool direction_opt,
                 Vec2* result) {
  const Line& line = lines[k];
  const double dot = line.point.dot(line.dir);
  const double disc = dot * dot + radius * radius - line.point.squaredNorm();
  if (disc < 0.0) return false;  // the line misses the speed disc
  const double root = std::sqrt(disc);
  double t_lo = -dot - root;
  double t_hi = -dot + root;
  for (size_t i = 0; i < k; ++i) {
    const double denom = Cross(line.dir, lines[i].dir);
    const double numer = Cross(lines[i].dir, line.point - lines[i].point);
    if (std::abs(denom) <= kEps) {
      if (numer < 0.0) return false;  // parallel and entirely outside lines[i]
      continue;
    }
    const double t = numer / denom;
    if (denom >= 0.0) {
      t_hi = std::min(t_hi, t);
    } else {
      t_lo = std::max(t_lo, t);
    }
    if (t_lo > t_hi) return false;
  }
  double t;
  if (direction_opt) {
    t = opt.dot(line.dir) > 0.0 ? t_hi : t_lo;
  } else {
    t = std::clamp(line.dir.dot(opt - line.point), t_lo, t_hi);
  }
  *result = line.point + t * line.dir;
  return true;
}

// v shortened to length `radius` if it is longer.
Vec2 ClampToDisc(const Vec2& v, double radius) {
  return v.squaredNorm() > radius * radius ? Vec2(v.normalized() * radius) : v;
}

// The velocity closest to `opt` (or, with direction_opt, furthest along the unit vector `opt`) within the
// disc of `radius` and all half-planes. Returns lines.size() on success, else the index of the first line
// that could not be satisfied (result then holds the optimum of the lines before it).
size_t SolvePlanes(const std::vector<Line>& lines, double radius, const Vec2& opt, bool direction_opt,
                   Vec2* result) {
  *result = direction_opt ? Vec2(opt * radius) : ClampToDisc(opt, radius);
  for (size_t i = 0; i < lines.size(); ++i) {
    if (Cross(lines[i].dir, lines[i].point - *result) > 0.0) {
      const Vec2 kept = *result;
      if (!SolveOnLine(lines, i, radius, opt, direction_opt, result)) {
        *result = kept;
        return i;
      }
    }
  }
  return lines.size();
}

// Infeasible case: keeps lines[0..num_hard) satisfied and minimises the largest violation of the others,
// starting from the first failed line `begin`.
void SolveLeastPenetration(const std::vector<Line>& lines, size_t num_hard, size_t begin, double radius,
                           std::vector<Line>* projected, Vec2* result) {
  double penetration = 0.0;
  for (size_t i = begin; i < lines.size(); ++i) {
    if (Cross(lines[i].dir, lines[i].point - *result) <= penetration) continue;
    // Constrain the other soft lines to where they are violated no more than lines[i] is.
    projected->assign(lines.begin(), lines.begin() + static_cast<std::ptrdiff_t>(num_hard));
    for (size_t j = num_hard; j < i; ++j) {
      Line mid;
      const double det = Cross(lines[i].dir, lines[j].dir);
      if (std::abs(det) <= kEps) {
        if (lines[i].dir.dot(lines[j].dir) > 0.0) continue;  // same direction: lines[i] alone decides
        mid.point = 0.5 * (lines[i].point + lines[j].point);
      } else {
        const double t = Cross(lines[j].dir, lines[i].point - lines[j].point) / det;
        mid.point = lines[i].point + t * lines[i].dir;
      }
      mid.dir = UnitOr(lines[j].dir - lines[i].dir, lines[i].dir);
      projected->push_back(mid);
    }
    const Vec2 kept = *result;
    if (SolvePlanes(*projected, radius, LeftNormal(lines[i].dir), true, result) < projected->size()) {
      // Only rounding can make this fail: the previous result satisfied these constraints.
      *result = kept;
    }
    penetration = Cross(lines[i].dir, lines[i].point - *result);
  }
}

}  // namespace

void ComputeOrcaVelocities(const std::vector<OrcaAgent>& agents, const OrcaObstacles& obstacles,
                           const OrcaParams& params, double dt, std::vector<Vec2>* new_velocities) {
  assert(params.Validate().ok());
  assert(dt > 0.0);
  Scratch& scratch = ThreadScratch();
  const Eigen::Matrix2d keep_right = Eigen::Rotation2Dd(-params.keep_right).toRotationMatrix();
  new_velocities->resize(agents.size());
  for (int i = 0; i < static_cast<int>(agents.size()); ++i) {
    const OrcaAgent& a = agents[i];
    if (!a.steered) {
      (*new_velocities)[i] = a.velocity;
      continue;
    }
    scratch.lines.clear();
    const double obstacle_range = ObstacleRange(params.time_horizon_obst, a.max_speed, a.radius);
    FindEdgeNeighbors(obstacles, a.position, obstacle_range, &scratch.candidates, &scratch.edges);
    AddObstacleLines(a, obstacles, scratch.edges, params.time_horizon_obst, &scratch.lines);
    const size_t num_obstacle_lines = scratch.lines.size();
    FindAgentNeighbors(agents, i, params, &scratch.agents);
    size_t num_hard = num_obstacle_lines;
    if (params.unsteered_hard) {
      // Unsteered neighbours' lines right after the obstacles', hard with them; the steered ones after.
      scratch.hard_agents.clear();
      scratch.soft_agents.clear();
      for (const AgentNeighbor& nb : scratch.agents) {
        (agents[nb.index].steered ? scratch.soft_agents : scratch.hard_agents).push_back(nb);
      }
      AddAgentLines(i, agents, scratch.hard_agents, params, dt, &scratch.lines);
      num_hard = scratch.lines.size();
      AddAgentLines(i, agents, scratch.soft_agents, params, dt, &scratch.lines);
    } else {
      AddAgentLines(i, agents, scratch.agents, params, dt, &scratch.lines);
    }

    Vec2 v = ClampToDisc(a.pref_velocity, a.max_speed);
    const bool permitted = std::all_of(scratch.lines.begin(), scratch.lines.end(), [&v](const Line& line) {
      return Cross(line.dir, line.point - v) <= 0.0;
    });
    if (permitted) {
      (*new_velocities)[i] = v;
      continue;
    }
    const Vec2 opt = params.keep_right > 0.0 ? Vec2(keep_right * a.pref_velocity) : a.pref_velocity;
    const size_t failed = SolvePlanes(scratch.lines, a.max_speed, opt, false, &v);
    if (failed < scratch.lines.size()) {
      // Hard agent lines the obstacles leave no room for are relaxed like the others.
      if (failed < num_hard) num_hard = num_obstacle_lines;
      SolveLeastPenetration(scratch.lines, num_hard, failed, a.max_speed, &scratch.projected, &v);
    }
    (*new_velocities)[i] = v;
  }
}

}  // namespace socnav::ped
