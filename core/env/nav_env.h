// NavEnv: one environment of the navigation POMDP. See env.h for the observation, action and config.
#pragma once

#include <memory>
#include <vector>

#include "core/env/env.h"
#include "core/ped/crowd.h"
#include "core/plan/planner.h"

namespace socnav::env {

class Scene;  // per-layout precomputation shared by environments (scene.h)

// Compiles what every environment of one layout shares: ORCA obstacles, pedestrian route fields, the
// planner's clearance map. Fails with a message naming the layout when it cannot host episodes.
Result<std::shared_ptr<const Scene>> BuildScene(std::shared_ptr<const layout::Layout> layout,
                                                const EnvConfig& config);
const layout::Layout& SceneLayout(const Scene& scene);

class NavEnv {
 public:
  // `config` must Validate(). Not thread-safe; distinct NavEnvs may step on distinct threads.
  NavEnv(std::shared_ptr<const Scene> scene, const EnvConfig& config);
  ~NavEnv();
  NavEnv(const NavEnv&) = delete;
  NavEnv& operator=(const NavEnv&) = delete;

  // Starts an episode: samples robot start and goal (with a planned path) and pedestrians from the layout's
  // areas. `pedestrians` < 0 takes the config's or the layout's count. Fails only when no valid episode can
  // be sampled (the message says why: e.g. "no path from any sampled start to goal").
  Status Reset(uint64_t seed, int pedestrians = -1);

  // Advances one action step (dt). Must not be called after the episode ended (Done()).
  StepResult Step(const Action& action);

  bool Done() const;
  const float* Observation() const;          // kObsDim floats
  const EpisodeMetrics& Metrics() const;     // of the current episode (final once Done())

  // Read-only state, for baselines, recording and tests. World frame unless stated.
  geom::Vec2 RobotPosition() const;
  double RobotHeading() const;               // rad
  double RobotV() const;                     // m/s, actual (after the controller)
  double RobotW() const;                     // rad/s, actual
  const std::vector<geom::Vec2>& PedestrianPositions() const;
  const std::vector<geom::Vec2>& PedestrianVelocities() const;
  const std::vector<float>& LidarRanges() const;   // metres, robot frame
  geom::Vec2 Goal() const;
  const std::vector<geom::Vec2>& Path() const;     // global path resampled at waypoint_spacing
  int NextWaypoint() const;                        // index into Path() of the window's first waypoint
  const layout::Layout& Layout() const;
  const EnvConfig& Config() const;
  uint64_t EpisodeSeed() const;

  // The episode so far in the socnav-episode/1 format (docs/api.md); frames only when config.record.
  nlohmann::json Recording() const;

  // Time spent in each phase since construction, for benchmarks (seconds).
  struct Profile { double pedestrians = 0, robot = 0, physics = 0, lidar = 0, rest = 0; long steps = 0; };
  const Profile& GetProfile() const;
  void EnableProfile(bool on);
  // Resets through the original, uncached path (OMPL's stock planner set-up): the same episodes, slower.
  // For bench_eval / bench_sim's side-by-side figures and the equivalence tests.
  void SetReferenceReset(bool on);
  // Plans the robot's path through another RRT-Connect implementation (plan::RrtPath; kOwn is the default):
  // the same episodes. For bench_reset's side-by-side figures.
  void SetResetPlanner(plan::RrtPath path);

  // For tests: places the robot and the pedestrians (positions, velocities zero) and recomputes the
  // observation; the episode continues from there.
  void PlaceForTest(const geom::Vec2& robot, double heading, const std::vector<geom::Vec2>& pedestrians);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The pedestrian model's parameters as the environment configures them.
ped::CrowdParams CrowdParamsOf(const EnvConfig& config);
// The robot in the pedestrians' ORCA under `pedestrians.robot_agent` "participant": a pedestrian-like agent at
// `position` with the robot's ORCA radius (robot radius + robot_margin) that wants to stand still; `velocity`
// is the one ORCA computed for it the step before.
ped::OrcaAgent ParticipantRobotAgent(const EnvConfig& config, const geom::Vec2& position, const geom::Vec2& velocity);

// PSO term of one step: sum over pedestrians of how far the robot is inside the pedestrian's personal space
// (the pedestrian's disc grown by s = personal_space),
//   overlap_j = max(0, r_robot + r_ped + s - |p_robot - p_j|),
// in metres; the episode's PSO (cm) is 100 * mean over steps of this sum. With contact collisions the overlap
// is at most s; with centre collisions (the paper's) the robot may come closer than touching without a
// collision, and the overlap counts the whole depth, up to r_robot + r_ped + s - collision_distance.
double PsoOverlap(const geom::Vec2& robot, double robot_radius, const std::vector<geom::Vec2>& pedestrians,
                  double pedestrian_radius, double personal_space);

}  // namespace socnav::env
