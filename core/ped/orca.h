// ORCA: optimal reciprocal collision avoidance for pedestrians among each other and static polygon obstacles
// (van den Berg, Guy, Lin, Manocha, "Reciprocal n-body collision avoidance", 2011), obstacles handled as in
// the RVO2 library. Our own implementation.
//
// Each steered agent gets one half-plane of permitted velocities per neighbouring agent (it takes half of the
// avoidance, trusting the other to take the other half) and one per nearby obstacle edge (it takes all of
// it), then picks the velocity closest to its preferred one inside its speed disc and all half-planes. When
// they admit no common velocity, obstacle half-planes (and, with unsteered_hard, those towards unsteered
// agents) stay hard and the largest violation of the others is minimised.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/base/status.h"
#include "core/geom/geom.h"

namespace socnav::ped {

// Defaults are CrowdNav's.
struct OrcaParams {
  double neighbor_dist = 10.0;     // m, > 0: agents whose centres are farther than this are ignored
  int max_neighbors = 10;          // > 0: at most this many closest agents are avoided
  double time_horizon = 5.0;       // s, > 0: agent-agent collisions within this time are avoided
  double time_horizon_obst = 5.0;  // s, > 0: agent-obstacle collisions within this time are avoided
  // Share, in [0.5, 1], of the avoidance a steered agent takes towards an unsteered one (which will not
  // reciprocate). 0.5 is plain ORCA, as CrowdNav runs it with the robot visible to the pedestrians.
  double unsteered_responsibility = 0.5;
  // true: the half-planes towards unsteered agents are as hard as the obstacles' (kept when the others are
  // relaxed, relaxed only when they and the obstacles admit no velocity). false: plain ORCA, they are
  // relaxed with the other agents'.
  bool unsteered_hard = false;
  // rad, in [0, 0.2]. When its preferred velocity is not permitted, an agent optimises towards that velocity
  // turned clockwise by this angle, so that two agents meeting head-on on one line both turn the same way
  // (each to its right) instead of stalling face to face as plain ORCA (0) does. It does not resolve every
  // symmetric encounter: agents swapping places across a circle can still jam in the middle.
  // An agent whose preferred velocity is permitted gets it unchanged.
  double keep_right = 0.01;

  // OK, or an error naming the first field out of range.
  Status Validate() const;
};

// ORCA's max_neighbors for a pedestrian config's `configured` count, where 0 means every pedestrian (the paper
// profile: pedestrians.max_neighbors 0, CrowdParams::orca): `pedestrians`, at least 1.
inline int MaxNeighborsFor(int configured, int pedestrians) {
  return configured > 0 ? configured : (pedestrians > 1 ? pedestrians : 1);
}

struct OrcaAgent {
  geom::Vec2 position = geom::Vec2::Zero();       // m
  geom::Vec2 velocity = geom::Vec2::Zero();       // m/s, the current one
  geom::Vec2 pref_velocity = geom::Vec2::Zero();  // m/s, where the agent would like to go
  double radius = 0.3;                            // m, > 0
  double max_speed = 2.0;                         // m/s, >= 0
  // false: the agent is seen by the others (e.g. the robot, whose velocity is its own) but not computed.
  bool steered = true;
};

// Static obstacles, built once from polygons. Each polygon is a closed loop (its last vertex joins the
// first); a solid polygon runs counter-clockwise, one given clockwise is reversed; a 2-vertex polygon is a
// thin wall that blocks from both sides. Consecutive repeated vertices are merged; a polygon left with fewer
// than two vertices is dropped (counted by num_dropped()). Agents are expected to be outside every polygon.
// Immutable after construction: safe to share read-only between threads.
class OrcaObstacles {
 public:
  // One polygon vertex together with the edge from it to the next vertex of its polygon. The solid side of
  // the edge is its left.
  struct Vertex {
    geom::Vec2 point = geom::Vec2::Zero();     // m
    geom::Vec2 unit_dir = geom::Vec2::UnitX();  // unit vector from point towards vertices()[next].point
    double length = 0.0;                        // m, > 0: of the edge to the next vertex
    int next = -1;                              // index in vertices() of the next vertex of the polygon
    int prev = -1;                              // index in vertices() of the previous vertex
    bool convex = true;  // the boundary turns left (or goes straight) here; always true on a thin wall
  };

  OrcaObstacles() = default;  // no obstacles
  explicit OrcaObstacles(const std::vector<geom::Polygon>& polygons);
  // With `as_given`, every loop keeps its orientation: its solid side is the left of each edge. A loop that
  // runs clockwise then encloses free space (a room's outline seen from inside).
  OrcaObstacles(const std::vector<geom::Polygon>& polygons, bool as_given);

  const std::vector<Vertex>& vertices() const { return vertices_; }
  size_t num_edges() const { return vertices_.size(); }
  size_t num_dropped() const { return num_dropped_; }

  // The edge index: a uniform grid over the edges' bounding box, each cell holding a bit set of the edges
  // whose bounding box overlaps it. EdgesNear returns, in ascending order, a superset of the edges that come
  // within `range` of pos (the union of the sets of the cells the square pos +- range overlaps); with the
  // index off, every edge. ComputeOrcaVelocities tests these with the same arithmetic as a scan
  // of every edge and orders the neighbours by (distance, index), so its result is bitwise the same either
  // way (orca_index_test checks it on every shipped layout).
  // With PrepareRange(r) done and range <= r, the set comes from pos's cell of a finer grid that lists, per
  // cell, the edges within r of some point of the cell: a few edges beyond range instead of a few dozen.
  void EdgesNear(const geom::Vec2& pos, double range, std::vector<int>* out) const;
  // EdgesNear less edges whose outer (right) side pos cannot be on: with the per-cell lists, those whose
  // line has the whole of pos's cell on its inner side by more than 1e-9 m (ORCA skips an edge with pos on
  // its inner side, so its neighbours are the same), nearest the cell's centre first (ties by index);
  // otherwise EdgesNear's set, ascending. The edges are read in place from the lists where those serve
  // (nothing is copied), else gathered into *scratch; the span is valid while the obstacles and *scratch are.
  struct EdgeSpan {
    const int* first;
    const int* last;
    const int* begin() const { return first; }
    const int* end() const { return last; }
    size_t size() const { return static_cast<size_t>(last - first); }
  };
  EdgeSpan FacingEdgesNear(const geom::Vec2& pos, double range, std::vector<int>* scratch) const;
  // Builds the per-cell edge lists for queries of range <= `range` (the agents' obstacle range). Not
  // thread-safe: call before the obstacles are shared. Skipped (the bit sets serve) when the lists would
  // exceed 2^22 entries.
  void PrepareRange(double range);
  // On by default; off for comparisons against the full scan (tests, benchmarks). Not thread-safe.
  void set_indexed(bool on) { indexed_ = on; }
  bool indexed() const { return indexed_; }

 private:
  void BuildIndex();
  long ListCell(const geom::Vec2& pos) const;  // pos's cell of the per-cell lists, -1 outside their grid

  std::vector<Vertex> vertices_;
  size_t num_dropped_ = 0;
  bool indexed_ = true;
  geom::Vec2 grid_origin_ = geom::Vec2::Zero();  // m: the lower-left corner of cell (0, 0)
  double cell_ = 1.0;                            // m: cell side
  int nx_ = 0, ny_ = 0;                          // cells per axis
  int words_ = 0;                                 // 64-bit words per cell's edge set
  std::vector<uint64_t> cell_bits_;              // nx * ny sets of words_ words, cells row-major in y
  // PrepareRange's lists: cells of list_cell_ m from list_origin_, row-major in y; cell c's edges are
  // list_edges_[list_start_[c] .. list_start_[c + 1]), ascending.
  double list_range_ = -1.0;  // < 0: no lists
  double list_cell_ = 0.5;
  geom::Vec2 list_origin_ = geom::Vec2::Zero();
  int list_nx_ = 0, list_ny_ = 0;
  std::vector<int> list_start_, list_edges_;
  // The same cells, only the edges that may face the cell, nearest the cell's centre first.
  std::vector<int> facing_start_, facing_edges_;
};

// The distance within which an agent considers obstacle edges: how far it can go within time_horizon_obst,
// plus its radius. (OrcaObstacles::PrepareRange takes the largest an environment's agents ask for.)
inline double ObstacleRange(double time_horizon_obst, double max_speed, double radius) {
  return time_horizon_obst * max_speed + radius;
}

// Computes every steered agent's new velocity for a step of dt seconds (> 0: overlapping agents are pushed
// apart within it) from the current state of all agents: all velocities are computed before any is applied,
// and the result does not depend on the order of `agents` (permuting it permutes the output bitwise).
// (*new_velocities)[i] == agents[i].velocity for agents with steered == false; the vector is resized to
// agents.size(). An agent considers the obstacle edges within ObstacleRange(time_horizon_obst, max_speed,
// radius) of its centre, and the max_neighbors closest other agents within neighbor_dist. `params` must be
// valid.
// Deterministic; thread-safe for distinct outputs (scratch space is thread-local, so calls allocate nothing
// once a thread has seen its largest problem).
void ComputeOrcaVelocities(const std::vector<OrcaAgent>& agents, const OrcaObstacles& obstacles,
                           const OrcaParams& params, double dt, std::vector<geom::Vec2>* new_velocities);

}  // namespace socnav::ped
