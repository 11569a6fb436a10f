// NavEnv: the POMDP the robot learns in (one environment), and VectorEnv: several with auto-reset.
//
// The compiled Scene (a layout plus what is precomputed for it) is immutable and shared by every environment;
// the episode state lives in NavEnv. Step is a fixed sequence of phases: pedestrian velocities (ORCA, all
// computed before any is applied), robot controller and kinematics, physics contacts, lidar, reward and
// termination. Same seed -> bit-identical episode, whatever the number of environments or threads.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/rng.h"
#include "core/base/status.h"
#include "core/geom/geom.h"

namespace socnav::layout { struct Layout; }

namespace socnav::env {

// Observation layout (one float vector of kObsDim), all in the robot frame:
//   [0]            goal distance / kGoalDistanceScale, clipped to [0, kMaxGoalDistanceObs]
//   [1], [2]       cos and sin of the goal bearing (polar angle)
//   [3, 3+128)     lidar ranges / range_max, in [0, 1]; beam i at -fov/2 + i*fov/(beams-1)
//   [131, 143)     6 reference waypoints (x, y) / kWaypointScale, clipped to [-kMaxWaypointObs, kMaxWaypointObs]
inline constexpr int kLidarBeams = 128;
inline constexpr int kNumWaypoints = 6;
inline constexpr int kGoalOffset = 0;
inline constexpr int kLidarOffset = 3;
inline constexpr int kWaypointOffset = kLidarOffset + kLidarBeams;
inline constexpr int kObsDim = kWaypointOffset + 2 * kNumWaypoints;  // 143
inline constexpr double kGoalDistanceScale = 10.0;   // m
inline constexpr double kMaxGoalDistanceObs = 3.0;
inline constexpr double kWaypointScale = 6.0;        // m
inline constexpr double kMaxWaypointObs = 2.0;

// Lower and upper bound of every observation entry, for checks and normalisation.
void ObservationBounds(std::array<float, kObsDim>* lo, std::array<float, kObsDim>* hi);

struct Action {
  double v = 0.0;  // m/s, clipped to [RobotConfig::v_min, v_max]
  double w = 0.0;  // rad/s, clipped to [-w_max, w_max]
};

enum class Outcome { kNone, kSuccess, kPedestrianCollision, kObstacleCollision, kTimeout };
const char* OutcomeName(Outcome o);  // "success", "pedestrian_collision", "obstacle_collision", "timeout"

// Per-episode figures, complete when the episode has ended.
struct EpisodeMetrics {
  Outcome outcome = Outcome::kNone;
  int steps = 0;
  double path_length = 0.0;   // m travelled by the robot
  double time = 0.0;          // s
  double pso_cm = 0.0;        // mean over steps of the summed personal-space overlap, cm (see PsoOverlap)
  double episode_return = 0.0;
};

struct StepResult {
  double reward = 0.0;
  bool terminated = false;  // success or collision: no bootstrapping
  bool truncated = false;   // time limit (or numerical trouble): bootstrap through it
  Outcome outcome = Outcome::kNone;
};

// The robot: a differential-drive base (Turtlebot-sized), commanded through a velocity controller.
struct RobotConfig {
  double radius = 0.18;         // m, > 0
  double v_min = -0.2;          // m/s
  double v_max = 1.0;           // m/s, > v_min
  double w_max = 0.5;           // rad/s, > 0; w in [-w_max, w_max]
  double accel_v = 2.5;         // m/s^2, > 0: linear acceleration limit of the velocity controller
  double accel_w = 4.0;         // rad/s^2, > 0: angular acceleration limit
  int substeps = 10;            // > 0: controller and kinematics substeps per action step
};

struct PedestrianConfig {
  double radius = 0.3;            // m
  double pref_speed = 2.0;        // m/s, paper's preferred speed
  double max_speed = 2.0;         // m/s, >= pref_speed
  double personal_space = 0.10;   // m, for PSO
  double neighbor_dist = 10.0;    // m, ORCA
  int max_neighbors = 10;         // ORCA
  double time_horizon = 5.0;      // s, ORCA agent-agent
  double time_horizon_obst = 2.0; // s, ORCA agent-obstacle (choice: CrowdNav's 5 s, meant for open space,
                                  // has pedestrians crawl towards every wall ahead)
  double goal_tolerance = 0.5;    // m: within this of its goal a pedestrian takes a new one
  double patience = 15.0;         // s without progress (a jam) before a pedestrian takes a new goal
  bool robot_visible = true;      // pedestrians see the robot as an ORCA agent
  // Share in [0.5, 1] of the avoidance a pedestrian takes towards the robot. 0.5 is plain ORCA: pedestrians
  // expect the robot to do half, and walk into one that stands still. 1 (choice) has them give way to it, as
  // people do to a robot they see; measured with ROS-NAV on WALLS-I, 6 pedestrians, 60 episodes:
  // 0.5 -> 25% pedestrian collisions, 1 -> 1.7% (the paper's ROS-NAV: 1%).
  double robot_responsibility = 1.0;
  // m added to the robot's radius as pedestrians see it (choice: 0.15, their personal space of 0.10 plus what
  // the robot can deviate from the constant velocity ORCA predicts within a step, accel_v * dt^2 / 2 = 0.08).
  // ORCA lets agents touch and a touch is a collision; with 0.05 pedestrians ran into the robot from behind
  // and beside whenever it braked or turned (measured with the run-5 T1 policy, 300 episodes: WALLS-H 6
  // pedestrians 22% pedestrian collisions at 0.05, 1.3% at 0.15 with robot_hard; a robot standing still in
  // WALLS-H was hit in 12% of 100 episodes at 0.05, 0% at 0.15).
  double robot_margin = 0.15;
  // true (choice): the robot is as hard a constraint as a wall for the pedestrians, relaxed only when the
  // walls leave no room; false: plain ORCA relaxes it with the other pedestrians' when a crowd leaves no
  // velocity, and a squeezed pedestrian walks into the robot (a robot standing still in WALLS-I among 16
  // pedestrians: hit in 1 of 100 episodes soft, 0 hard).
  bool robot_hard = true;
};

struct LidarConfig {
  int beams = kLidarBeams;            // fixed by the observation layout
  double fov = 270.0 * M_PI / 180.0;  // rad
  double range_max = 10.0;            // m
};

// Reward R = goal + timestep + collision + potential + waypoint (paper, Sec. III).
struct RewardConfig {
  double goal = 1.0;            // on success
  double timestep = -0.001;     // every step
  double collision = -1.0;      // on any collision (terminal)
  double potential = 0.3;       // per metre of progress towards the next waypoint (choice)
  double waypoint = 0.01;       // per waypoint reached (choice)
};

struct EnvConfig {
  RobotConfig robot;
  PedestrianConfig pedestrians;
  LidarConfig lidar;
  RewardConfig reward;
  double dt = 0.25;                 // s, action time step
  int max_steps = 500;              // steps: 125 s
  double goal_tolerance = 0.5;      // m
  double waypoint_spacing = 1.0;    // m
  double waypoint_reached = 0.5;    // m: the window advances within this of the next waypoint
  int physics_substeps = 2;         // > 0: Box2D contact updates per action step
  int pedestrians_min = -1;         // < 0: the layout's default count; else sampled in [min, max] per episode
  int pedestrians_max = -1;
  std::string planner = "ompl";     // "ompl" (RRT-Connect + shortcut) or "grid" (A* on the clearance grid)
  double planner_clearance = 0.3;   // m beyond the robot radius kept by the global path where it can (choice:
                                    // less has paths hug door jambs); 0.05 m through narrower passages
  bool record = false;              // keep every step for Recording()

  Status Validate() const;
  // Reads overrides from JSON (unknown keys are errors; e.g. {"reward": {"potential": 0.5}, "max_steps": 300}).
  static Result<EnvConfig> FromJson(const nlohmann::json& j, const EnvConfig& base);
  static Result<EnvConfig> FromJson(const nlohmann::json& j);
  nlohmann::json ToJson() const;
};

}  // namespace socnav::env
