#include "core/baselines/orca_policy.h"

#include <algorithm>
#include <cmath>

#include "core/base/json_util.h"
#include "core/env/nav_env.h"
#include "core/layout/layout.h"

namespace socnav::baselines {

using geom::Vec2;

Status OrcaPolicyParams::Validate() const {
  if (!(lookahead > 0)) return Status::Error("lookahead: must be positive");
  if (!(safety_margin >= 0)) return Status::Error("safety_margin: must be >= 0");
  if (!(heading_gain > 0)) return Status::Error("heading_gain: must be positive");
  if (!(time_horizon > 0) || !(time_horizon_obst > 0)) return Status::Error("time_horizon: must be positive");
  return Status::Ok();
}

Result<OrcaPolicyParams> OrcaPolicyParams::FromJson(const nlohmann::json& j) {
  OrcaPolicyParams p;
  if (Status s = json_util::ReadNumberFields(j, "params",
                                             {{"lookahead", &p.lookahead},
                                              {"safety_margin", &p.safety_margin},
                                              {"heading_gain", &p.heading_gain},
                                              {"time_horizon", &p.time_horizon},
                                              {"time_horizon_obst", &p.time_horizon_obst}});
      !s.ok())
    return s;
  if (Status s = p.Validate(); !s.ok()) return s.Context("params");
  return p;
}

OrcaPolicy::OrcaPolicy(const OrcaPolicyParams& params) : params_(params) {}

void OrcaPolicy::BeginEpisode(const env::NavEnv& env) {
  if (layout_ != &env.Layout() || !obstacles_) {
    layout_ = &env.Layout();
    obstacles_ = std::make_unique<ped::OrcaObstacles>(layout_->outlines, /*as_given=*/true);
  }
  last_velocity_ = Vec2::Zero();
}

env::Action OrcaPolicy::Act(const env::NavEnv& env) {
  if (!obstacles_ || layout_ != &env.Layout()) BeginEpisode(env);
  const env::EnvConfig& config = env.Config();
  const Vec2 pos = env.RobotPosition();
  const double heading = env.RobotHeading();
  // Carrot: the first path point beyond the lookahead, from the env's next waypoint on; the goal at the end.
  const auto& path = env.Path();
  Vec2 carrot = env.Goal();
  for (size_t i = std::max(0, env.NextWaypoint()); i < path.size(); ++i) {
    if ((path[i] - pos).norm() > params_.lookahead) {
      carrot = path[i];
      break;
    }
  }
  const Vec2 to = carrot - pos;
  const double v_max = config.robot.v_max;
  const double speed = std::min(v_max, (env.Goal() - pos).norm() / config.dt);
  std::vector<ped::OrcaAgent> agents(1);
  agents[0].position = pos;
  agents[0].velocity = Vec2(env.RobotV() * std::cos(heading), env.RobotV() * std::sin(heading));
  agents[0].pref_velocity = to.norm() > 1e-9 ? Vec2(to.normalized() * speed) : Vec2::Zero();
  agents[0].radius = config.robot.radius + params_.safety_margin;
  agents[0].max_speed = v_max;
  const auto& ped_pos = env.PedestrianPositions();
  const auto& ped_vel = env.PedestrianVelocities();
  for (size_t j = 0; j < ped_pos.size(); ++j) {
    ped::OrcaAgent a;
    a.position = ped_pos[j];
    a.velocity = ped_vel[j];
    a.radius = config.pedestrians.radius;
    a.max_speed = config.pedestrians.max_speed;
    a.steered = false;  // seen, not computed: the robot takes half the avoidance (plain ORCA)
    agents.push_back(a);
  }
  ped::OrcaParams op;
  op.neighbor_dist = config.pedestrians.neighbor_dist;
  op.max_neighbors = ped::MaxNeighborsFor(config.pedestrians.max_neighbors, static_cast<int>(ped_pos.size()));
  op.time_horizon = params_.time_horizon;
  op.time_horizon_obst = params_.time_horizon_obst;
  std::vector<Vec2> out;
  ped::ComputeOrcaVelocities(agents, *obstacles_, op, config.dt, &out);
  const Vec2 u = out[0];
  last_velocity_ = u;
  if (u.norm() < 1e-6) return {0.0, 0.0};
  const double err = geom::WrapAngle(std::atan2(u.y(), u.x()) - heading);
  env::Action a;
  a.w = std::clamp(params_.heading_gain * err, -config.robot.w_max, config.robot.w_max);
  a.v = std::clamp(u.norm() * std::cos(err), 0.0, v_max);
  return a;
}

}  // namespace socnav::baselines
