// Crowd: the pedestrians of an episode. Each walks its own route (PedestrianRouter carrots) to a goal in an end
// area, ORCA doing the local avoidance among pedestrians, walls and (optionally) the robot; on arrival it takes
// a new goal from the end areas, so traffic never dies out. A pedestrian that makes no progress for
// `patience` seconds (a jam it cannot clear) also takes a new goal, as people turn back.
// With layout.pedestrians_paired, a pedestrian spawned in starts[k] walks to ends[k], then back to the end
// area nearest starts[k], and so on, instead of drawing random end areas. With layout.pedestrian_circle
// (CrowdNav's circle crossing, layout.h) starts and goals are CrowdNav's: a random point of the circle with
// noise, its antipode, and a pedestrian that arrives stays there.
#pragma once

#include <cmath>
#include <vector>

#include "core/base/rng.h"
#include "core/base/status.h"
#include "core/layout/layout.h"
#include "core/ped/orca.h"
#include "core/ped/router.h"

namespace socnav::ped {

struct CrowdParams {
  double radius = 0.3;          // m
  double pref_speed = 2.0;      // m/s
  double max_speed = 2.0;       // m/s
  double goal_tolerance = 0.5;  // m: within this of its goal a pedestrian takes a new one
  double patience = 15.0;       // s without 0.3 m of progress towards its goal before it takes a new one
  // No backing off: a pedestrian whose ORCA velocity points more than backoff_angle (rad, in (0, pi]; pi
  // switches this off) away from the direction it wants to walk is held for the step (it does not move and
  // its velocity is zero), and so is every pedestrian within stop_radius (m) of it; after
  // stop_patience consecutive held steps it takes a new goal.
  double backoff_angle = M_PI;
  double stop_radius = 1.0;
  int stop_patience = 20;
  OrcaParams orca;  // orca.max_neighbors 0: the number of pedestrians
};

class Crowd {
 public:
  // All references must outlive the crowd (they belong to the shared Scene).
  Crowd(const layout::Layout& layout, const PedestrianRouter& router, const OrcaObstacles& obstacles,
        const CrowdParams& params);

  // Places `n` pedestrians without overlap in random start areas, at least `gap` m from `keep_clear` (the
  // robot's start), each with a goal. Fails, naming the layout, when they do not fit. On a circle-crossing
  // layout, starts and goals also keep `gap` from `robot_goal` (when given).
  Status Spawn(int n, const geom::Vec2& keep_clear, double gap, Rng& rng, const geom::Vec2* robot_goal = nullptr);

  // Computes every pedestrian's velocity for a step of dt seconds from the current state of all (goals are
  // renewed first), and which pedestrians are held this step. `robot`, if not null, is an ORCA agent among
  // them: unsteered (the pedestrians see its velocity and avoid it) or steered (a participant: ORCA also
  // computes its velocity, written to *robot_velocity when that is not null).
  void ComputeVelocities(const OrcaAgent* robot, double dt, Rng& rng, geom::Vec2* robot_velocity = nullptr);
  // Moves every pedestrian that is not held by its velocity for h seconds.
  void Advance(double h);

  int size() const { return static_cast<int>(pos_.size()); }
  const std::vector<geom::Vec2>& positions() const { return pos_; }
  // The velocities of the step (zero for a held pedestrian).
  const std::vector<geom::Vec2>& velocities() const { return vel_; }
  // Whether pedestrian i is held (does not move) in the current step.
  bool held(int i) const { return held_[i] != 0; }
  // Pedestrian-steps held in this episode.
  long held_steps() const { return held_steps_total_; }
  const std::vector<geom::Vec2>& goals() const { return goal_; }
  long goals_reached() const { return goals_reached_; }
  // Goals reached by pedestrian i in this episode.
  const std::vector<int>& arrivals() const { return arrivals_; }
  long goals_abandoned() const { return goals_abandoned_; }

  // What ORCA was given at the last ComputeVelocities: the pedestrians' agents, then the robot's (benchmarks
  // replay them).
  const std::vector<OrcaAgent>& orca_agents() const { return agents_; }

  // For tests: replaces the pedestrians (velocities zero, new goals).
  void Place(const std::vector<geom::Vec2>& positions, Rng& rng);

 private:
  void NewGoal(int i, Rng& rng);
  Status SpawnOnCircle(int n, const geom::Vec2& robot_start, double gap, const geom::Vec2* robot_goal, Rng& rng);
  void ResetState(size_t m);  // per-pedestrian state for m pedestrians, all fresh (positions aside)

  const layout::Layout& layout_;
  const PedestrianRouter& router_;
  const OrcaObstacles& obstacles_;
  CrowdParams params_;
  std::vector<geom::Vec2> pos_, vel_, goal_, carrot_;
  std::vector<int> end_, carrot_age_, stalled_, arrivals_;
  std::vector<int> arrived_;  // circle crossing: the pedestrian has reached its goal (and stays)
  std::vector<int> held_, held_for_;  // held this step; consecutive steps held
  std::vector<int> home_, leg_;  // paired layouts: start area of each pedestrian; 0 outbound, 1 on the way back
  std::vector<int> back_end_;    // paired layouts: per start area, the end area nearest its centre
  std::vector<double> best_;  // closest distance to the current goal so far
  std::vector<OrcaAgent> agents_;
  std::vector<geom::Vec2> new_vel_;
  long goals_reached_ = 0, goals_abandoned_ = 0, held_steps_total_ = 0;
};

}  // namespace socnav::ped
