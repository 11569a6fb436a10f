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
inline bool IsCollision(Outcome o) { return o == Outcome::kPedestrianCollision || o == Outcome::kObstacleCollision; }

// Draws of one episode before it counts as one that cannot be set up (its pedestrians do not fit beside the
// robot's start, no start and goal with a path): training's VectorEnv and evaluation's
// eval::ResetProtocolEpisode both draw an episode again up to this many draws in all.
inline constexpr int kEpisodeSetupDraws = 20;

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

// How the pedestrians move and what counts as touching one. Two named profiles set every field below (see
// ApplyPedestrianProfile and docs/env.md); a spec names one and may override single fields after it:
//   "paper" (default): the paper's pedestrians as its simulator's public code runs them (iGibson's
//     SocialNavRandomTask): plain reciprocal ORCA with the robot as a participant agent, no backing off,
//     and a pedestrian collision when the centres come within 0.3 m;
//   "courteous": pedestrians that give way to the robot entirely, see it 0.15 m larger than it is, treat it
//     as hard as a wall, and a collision is any contact of the bodies (socnav's model before the paper's);
//   "crowdnav": the humans of CrowdNav's circle crossing, the domain of the paper's comparison with SARL:
//     1 m/s, plain reciprocal ORCA with each other and with the robot (seen at its real velocity), a
//     collision is any contact.
struct PedestrianConfig {
  std::string profile = "paper";  // "paper", "courteous" or "crowdnav": the profile the fields were set from
  double radius = 0.3;            // m
  double pref_speed = 2.0;        // m/s, paper's preferred speed
  double max_speed = 2.0;         // m/s, >= pref_speed
  double personal_space = 0.10;   // m, for PSO
  double neighbor_dist = 5.0;     // m, > 0: ORCA neighbour distance (paper: iGibson's 5 m)
  int max_neighbors = 0;          // >= 0: ORCA neighbours; 0 = the number of pedestrians (paper: iGibson's)
  double time_horizon = 2.0;      // s, ORCA agent-agent (paper: iGibson's 2 s)
  double time_horizon_obst = 2.0; // s, ORCA agent-obstacle (paper: iGibson's 2 s; also the courteous
                                  // profile's: CrowdNav's 5 s has pedestrians crawl towards every wall ahead)
  double goal_tolerance = 0.3;    // m: within this of its goal a pedestrian takes a new one (paper: 0.3)
  double patience = 15.0;         // s without 0.3 m of progress (a jam) before a pedestrian takes a new goal
  double keep_right = 0.0;        // rad in [0, 0.2]: ORCA's clockwise nudge of a blocked preferred velocity
                                  // (OrcaParams::keep_right); 0 is plain ORCA (paper)
  bool robot_visible = true;      // pedestrians see the robot as an ORCA agent
  // "participant" (paper): the robot is an ORCA agent like a pedestrian, steered by ORCA with a preferred
  // velocity of zero; each step only its position is taken from the real robot, its velocity is ORCA's own
  // from the step before. Pedestrians thus expect it to do its half of every avoidance, which it does not.
  // "unsteered" (courteous): the robot is an ORCA agent that ORCA does not steer, with the real robot's
  // velocity; pedestrians take robot_responsibility of the avoidance towards it.
  std::string robot_agent = "participant";
  // m added to the robot's radius as pedestrians see it. Paper: 0.12, so that the robot enters ORCA with a
  // pedestrian's radius (0.30 m), as in iGibson. Courteous: 0.15, their personal space of 0.10 plus what the
  // robot can deviate within a step from the constant velocity ORCA predicts (accel_v * dt^2 / 2 = 0.08).
  double robot_margin = 0.12;
  // "unsteered" only: share in [0.5, 1] of the avoidance a pedestrian takes towards the robot (0.5 is plain
  // ORCA; courteous: 1, they give way to it entirely).
  double robot_responsibility = 0.5;
  // "unsteered" only: true has the robot's half-plane as hard for pedestrians as a wall's, relaxed only when
  // the walls leave no room (courteous); false relaxes it with the other pedestrians' when a crowd leaves no
  // velocity.
  bool robot_hard = false;
  // No backing off (paper, iGibson): a pedestrian whose ORCA velocity points more than backoff_angle away
  // from where it is heading does not move that step, and the pedestrians within stop_radius of it are held
  // too; after stop_patience consecutive held steps it takes a new goal. A held pedestrian's velocity is zero
  // (choice: iGibson leaves ORCA's computed velocity as the agent's state, so its neighbours expect it to
  // move away and walk into it; measured with the crowd alone for 500 s, goals reached / abandoned / least
  // centre gap between pedestrians: WALLS-C 4 pedestrians 39 / 189 / 0.09 m kept, 100 / 7 / 0.36 m zero;
  // WALLS-E 12: 638 / 117 / 0.08 m kept, 817 / 3 / 0.36 m zero). backoff_angle = pi switches this off
  // (courteous).
  double backoff_angle = 0.75 * M_PI;  // rad in (0, pi]: 135 deg
  double stop_radius = 1.0;            // m, >= 0
  int stop_patience = 20;              // steps, >= 1
  // What counts as hitting a pedestrian. "centre" (paper: iGibson's pedestrian_collision_threshold): the
  // robot's and a pedestrian's centres within collision_distance. "contact" (courteous): the robot's disc
  // touches a pedestrian's (centres within robot.radius + radius).
  std::string collision = "centre";
  double collision_distance = 0.3;  // m, > 0: "centre" only
};

// Sets every field of *p to the named profile's values ("paper", "courteous" or "crowdnav"); an error names
// the profile.
Status ApplyPedestrianProfile(const std::string& profile, PedestrianConfig* p);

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
  // With [min, max]: draw from [min, min(max, the layout's pedestrians.max)] instead, so that one range serves
  // layouts of different capacities (train.pedestrians_fit "layout"). Not in the env JSON: set by the trainer.
  bool pedestrians_up_to_layout = false;
  std::string planner = "ompl";     // "ompl" (RRT-Connect + shortcut) or "grid" (A* on the clearance grid)
  double planner_clearance = 0.3;   // m beyond the robot radius kept by the global path where it can (choice:
                                    // less has paths hug door jambs); 0.05 m through narrower passages
  // Where the preferred clearance fails (a door narrower than it): "tight" (default) keeps the whole path
  // planned at 0.05 m, which then hugs every corner on its way; "widened" moves that path's points back
  // towards planner_clearance wherever the free space allows (plan::WidenPath), so it keeps 0.05 m only in the
  // narrow passages themselves (choice beyond the paper, which says only "collision-free shortest path").
  std::string planner_narrow = "tight";
  // Which waypoints the reference window may skip (beyond the paper, which advances it only at a waypoint
  // reached within waypoint_reached): "near" (default) skips to a later waypoint of the window reached within
  // waypoint_reached, or past one the robot is level with and within 1.5 m of, wherever the walls are;
  // "in_sight" does so only when the waypoint the window then starts at is in sight of the robot (no occupied
  // cell on the straight line between them). With "near", a robot next to a wall a door's width from a path
  // that turns back along that wall can be level with the door's waypoints from the other side, and the window
  // then skips the door: its first waypoint lies behind the wall.
  std::string waypoint_skip = "near";
  bool record = false;              // keep every step for Recording()

  Status Validate() const;
  // Reads overrides from JSON (unknown keys are errors; e.g. {"reward": {"potential": 0.5}, "max_steps": 300}).
  static Result<EnvConfig> FromJson(const nlohmann::json& j, const EnvConfig& base);
  static Result<EnvConfig> FromJson(const nlohmann::json& j);
  nlohmann::json ToJson() const;
};

}  // namespace socnav::env
