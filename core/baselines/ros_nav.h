// ROS-NAV: an analogue of the ROS move_base pipeline the paper compares with (its tuned parameters):
//   layered costmap (costmap.h) -> global planner: Dijkstra on the global costmap (global_planner's costs,
//   neutral 50 + 3 * cell cost, cells at or above the inscribed cost impassable), replanned at 0.5 Hz ->
//   local planner: DWA (dwa_local_planner) sampling (v, w) in the acceleration window, simulating each sample
//   at constant velocity for sim_time and scoring
//     path_distance_bias * res * (cells from the end point to the path)
//   + goal_distance_bias * res * (cells from the end point to the local goal)
//   + occdist_scale * (largest cell cost along the trajectory)
//   (+ the alignment terms at a point forward_point_distance ahead of the end pose, as DWAPlanner), rejecting
//   trajectories through an inscribed or lethal cell.
// move_base's state machine: planner_patience 200 s, controller_patience 15 s, recovery behaviours and
// clearing rotation off, max_planning_retries -1: when no admissible trajectory exists the robot stops, and
// after controller_patience without one the goal is aborted (the robot stays put: a timeout).
//
// Control rate: the environment takes one command per 0.25 s step, so the controller runs once per step
// and the command is held over it (4 Hz, not move_base's 15 Hz); the dynamic window is sized for that hold
// (acceleration limit x 0.25 s), so every sample is reachable within the step.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/baselines/costmap.h"
#include "core/base/status.h"
#include "core/env/env.h"
#include "core/eval/policy.h"

namespace socnav::baselines {

struct RosNavParams {
  CostmapParams costmap;
  // move_base
  double planner_frequency = 0.5;     // Hz, > 0
  double planner_patience = 200.0;    // s
  double controller_patience = 15.0;  // s
  // global_planner (Dijkstra)
  double neutral_cost = 50.0;
  double cost_factor = 3.0;
  // dwa_local_planner
  double sim_time = 1.7;              // s, > 0
  double sim_granularity = 0.05;      // m between checked points of a trajectory
  double angular_sim_granularity = 0.1;  // rad
  int vx_samples = 8;                 // >= 1
  int vth_samples = 20;               // >= 1
  double min_vel_x = 0.0;             // m/s
  double max_vel_x = -1.0;            // m/s; < 0: the robot's v_max
  double max_rot_vel = -1.0;          // rad/s; < 0: the robot's w_max
  double path_distance_bias = 48.0;
  double goal_distance_bias = 24.0;
  double occdist_scale = 0.01;
  double forward_point_distance = 0.325;  // m
  double control_period = -1.0;       // s: the hold time sizing the window; < 0: the env's dt
  // The original, unoptimised implementation of the same computation (same decisions, slower): kept for
  // bench_eval's side-by-side figures and the equivalence test. Not a spec parameter.
  bool reference = false;
  // The global search of the optimised path: true, the goal-directed search (GuidedDijkstra); false,
  // PlanDijkstra's full one. The same plans; kept for bench_eval's side-by-side figures. Not a spec parameter.
  bool guided_search = true;

  Status Validate() const;
  // Overrides from a policy spec's "params" (unknown keys are errors).
  static Result<RosNavParams> FromJson(const nlohmann::json& j);
};

// One DWA decision, for tests and diagnostics.
struct DwaResult {
  bool valid = false;   // an admissible trajectory was found
  double v = 0.0, w = 0.0;
  double cost = 0.0;
  int admissible = 0;   // samples that passed
};

// PlanDijkstra's search made goal-directed: the same path (cell for cell, bit for bit), from far fewer cells.
//
// PlanDijkstra grows Dijkstra's ball from the goal until it reaches the robot: every cell nearer the goal
// than the robot. This one runs A* over the same graph, steered by a potential from a landmark field: the
// distances to a landmark cell (the robot's cell at the episode's first plan) over the costmap's floor, the
// lowest cost any window can give a cell (Costmap::floor_costs). Today's costs are never below the floor,
// so by the triangle inequality h(v) = lambda * max(0, min(L(v), F) - D) never overestimates the cost from
// v to the robot, where L is the landmark field, F the value at which its search stopped (just past the
// goal), D chosen from the robot's neighbours so that the last step into the robot's cell (which the
// planner enters at the neutral cost) keeps h consistent, and lambda = 0.98 leaves each edge a slack of
// 2 % of its weight (at least 1 in cost units), far above the float rounding of the sums (values are kept
// below 2^21, where one rounding is at most 0.125; the roundings of one edge's key cost it at most 0.75 of
// that slack). The queue files cells in buckets of 1/16 cost unit and pops them bucket by bucket: a cell
// popped before its final distance would need a cell on its shortest path still queued at least a quarter
// unit below it, in an earlier bucket; so a cell leaves the queue with its final distance, the same float
// as Dijkstra's. The robot's cell and every cell on a shortest path to it leave the queue before the search
// ends.
//
// The path then follows, from the robot, the parent that PlanDijkstra's relaxation order would have kept:
// among the neighbours u with dist(u) + len * weight == dist(v) in float, the least by (distance, cell
// index), the order in which Dijkstra pops. When an assumption fails (a distance or potential grows past
// 2^21, a cell would be improved after it left the queue, a key falls below the current bucket or too far
// above it for the queue's ring, the path walk finds no parent), Plan says
// kUnguided and the caller runs PlanDijkstra instead. A robot cell with no enterable neighbour is answered
// kNoPath at once: Dijkstra's search cannot reach it either.
class GuidedDijkstra {
 public:
  enum class Verdict { kFound, kNoPath, kUnguided };
  // Forgets the landmark field (a new episode, goal or costmap).
  void Forget() { field_.clear(); costmap_ = nullptr; }
  // Builds the landmark field for `goal` from the cell of `landmark` (Plan builds one from its start when it
  // has none for this costmap and goal). False when the landmark or goal is off the map, or the goal cannot
  // reach the landmark within 2^21 on the floor; Plan then says kUnguided for this goal without building
  // the field again, unless the landmark lay in an obstacle's inscribed band (then its next start is tried).
  bool Prepare(const Costmap& costmap, const geom::Vec2& landmark, const geom::Vec2& goal, double neutral_cost,
               double cost_factor);
  // PlanDijkstra's path and answer on today's costs of `costmap`, or kUnguided.
  Verdict Plan(const Costmap& costmap, const geom::Vec2& start, const geom::Vec2& goal, double neutral_cost,
               double cost_factor, std::vector<geom::Vec2>* path);
  // Cells taken from the queue by the last Plan (diagnostics).
  size_t last_pops() const { return last_pops_; }

 private:
  const Costmap* costmap_ = nullptr;
  int goal_idx_ = -1;
  double neutral_ = 0, factor_ = 0;
  std::vector<float> field_;  // landmark distances per padded cell; +inf where the search did not settle
  float stop_ = 0;            // F: every cell nearer the landmark than this is settled
  std::vector<float> dist_;
  std::vector<uint8_t> closed_;
  size_t last_pops_ = 0;
};

class RosNavPolicy : public eval::Policy {
 public:
  explicit RosNavPolicy(const RosNavParams& params = {});
  std::string Name() const override { return "ros-nav"; }
  void BeginEpisode(const env::NavEnv& env) override;
  env::Action Act(const env::NavEnv& env) override;

  // State for tests.
  const std::vector<geom::Vec2>& GlobalPlan() const { return plan_; }
  const DwaResult& LastDwa() const { return last_; }
  bool Aborted() const { return aborted_; }
  const Costmap* GetCostmap() const { return costmap_.get(); }

  // Dijkstra from goal to start on `costmap` (8-connected). False when the goal is unreachable.
  static bool PlanDijkstra(const Costmap& costmap, const geom::Vec2& start, const geom::Vec2& goal,
                           double neutral_cost, double cost_factor, std::vector<geom::Vec2>* path);
  // The original implementation (std::priority_queue, bounds-checked cost reads): the same path.
  static bool PlanDijkstraReference(const Costmap& costmap, const geom::Vec2& start, const geom::Vec2& goal,
                                    double neutral_cost, double cost_factor, std::vector<geom::Vec2>* path);

 private:
  // The dynamic window: the v and w samples, in the order both DWA implementations visit them.
  struct DwaSamples {
    std::vector<double> vs, ws;
  };
  DwaSamples Samples(double v, double w, const env::RobotConfig& robot, double period) const;
  // The original implementation: the local maps in full, then every rollout with its own cos and sin and
  // bounds-checked cost reads.
  DwaResult DwaReference(const geom::Vec2& pos, double heading, double v, double w, const env::RobotConfig& robot,
                         double period);
  void BuildLocalMapsReference(const geom::Vec2& pos);
  // The same decisions, faster: the rollouts first (inline cost reads), then the local maps' searches grown
  // only until every cell a score reads has its distance, then the scores.
  DwaResult DwaFast(const geom::Vec2& pos, double heading, double v, double w, const env::RobotConfig& robot,
                    double period);
  // The local maps' seeds (BuildLocalMapsReference's), their searches not yet run.
  void SeedLocalMaps(const geom::Vec2& pos);
  // A local map's breadth-first search resumed from queue[*head] until each cell of `cells` (window indices,
  // -1 for none) has its distance or the search is exhausted.
  void SettleLocalMap(const std::vector<int>& cells, std::vector<int>* dist, std::vector<int>* queue, size_t* head);

  RosNavParams params_;
  const layout::Layout* layout_ = nullptr;
  std::unique_ptr<Costmap> costmap_;
  std::vector<geom::Vec2> plan_;
  double time_ = 0.0, last_plan_time_ = -1e9, last_valid_time_ = 0.0, last_plan_ok_time_ = 0.0;
  bool aborted_ = false;
  geom::Vec2 goal_ = geom::Vec2::Zero();
  DwaResult last_;
  // Local maps over the costmap window: BFS cell distances to the path and to the local goal (-1: not
  // reached, or, in DwaFast, not yet reached).
  std::vector<int> path_dist_, goal_dist_;
  std::vector<int> queue_, goal_queue_;
  size_t path_head_ = 0, goal_head_ = 0;
  // DwaFast's scratch: per admissible rollout, its end and forward-point cells; the cells the scores read;
  // per window cell, whether a search still wants it.
  struct Rollout {
    double v, w;
    int obstacle;
    int end, forward;  // window cells, -1 outside the window
  };
  std::vector<Rollout> rollouts_;
  std::vector<int> reads_, wanted_cells_;
  std::vector<uint8_t> wanted_;
  GuidedDijkstra guided_;
};

}  // namespace socnav::baselines
