// Crowd: the pedestrians of an episode. Each walks its own route (PedestrianRouter carrots) to a goal in an end
// area, ORCA doing the local avoidance among pedestrians, walls and (optionally) the robot; on arrival it takes
// a new goal from the end areas, so traffic never dies out. A pedestrian that makes no progress for
// `patience` seconds (a jam it cannot clear) also takes a new goal, as people turn back.
// With layout.pedestrians_paired (CrowdNav's circle crossing), a pedestrian spawned in starts[k] walks to
// ends[k], then back to the end area nearest starts[k], and so on, instead of drawing random end areas.
#pragma once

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
  OrcaParams orca;
};

class Crowd {
 public:
  // All references must outlive the crowd (they belong to the shared Scene).
  Crowd(const layout::Layout& layout, const PedestrianRouter& router, const OrcaObstacles& obstacles,
        const CrowdParams& params);

  // Places `n` pedestrians without overlap in random start areas, at least `gap` m from `keep_clear` (the
  // robot's start), each with a goal. Fails, naming the layout, when they do not fit.
  Status Spawn(int n, const geom::Vec2& keep_clear, double gap, Rng& rng);

  // Computes every pedestrian's velocity for a step of dt seconds from the current state of all (goals are
  // renewed first). `robot`, if not null, is seen as an unsteered ORCA agent.
  void ComputeVelocities(const OrcaAgent* robot, double dt, Rng& rng);
  // Moves every pedestrian by its velocity for h seconds.
  void Advance(double h);

  int size() const { return static_cast<int>(pos_.size()); }
  const std::vector<geom::Vec2>& positions() const { return pos_; }
  const std::vector<geom::Vec2>& velocities() const { return vel_; }
  const std::vector<geom::Vec2>& goals() const { return goal_; }
  long goals_reached() const { return goals_reached_; }
  // Goals reached by pedestrian i in this episode.
  const std::vector<int>& arrivals() const { return arrivals_; }
  long goals_abandoned() const { return goals_abandoned_; }

  // For tests: replaces the pedestrians (velocities zero, new goals).
  void Place(const std::vector<geom::Vec2>& positions, Rng& rng);

 private:
  void NewGoal(int i, Rng& rng);
  void ResetState(size_t m);  // per-pedestrian state for m pedestrians, all fresh (positions aside)

  const layout::Layout& layout_;
  const PedestrianRouter& router_;
  const OrcaObstacles& obstacles_;
  CrowdParams params_;
  std::vector<geom::Vec2> pos_, vel_, goal_, carrot_;
  std::vector<int> end_, carrot_age_, stalled_, arrivals_;
  std::vector<int> home_, leg_;  // paired layouts: start area of each pedestrian; 0 outbound, 1 on the way back
  std::vector<int> back_end_;    // paired layouts: per start area, the end area nearest its centre
  std::vector<double> best_;  // closest distance to the current goal so far
  std::vector<OrcaAgent> agents_;
  std::vector<geom::Vec2> new_vel_;
  long goals_reached_ = 0, goals_abandoned_ = 0;
};

}  // namespace socnav::ped
