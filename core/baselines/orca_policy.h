// ORCA robot: a reference policy that drives the robot as an ORCA agent (core/ped/orca.h), as CrowdNav's
// ORCA baseline does. The robot's preferred velocity points at a carrot `lookahead` m down the env's global
// path; ORCA makes it avoid the pedestrians (seen as agents with their true velocities, who reciprocate
// half the avoidance, as they see the robot) and the walls; the holonomic velocity is then turned into a
// differential-drive command: w steers towards its direction, v is its component along the heading.
#pragma once

#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "core/base/status.h"
#include "core/eval/policy.h"
#include "core/ped/orca.h"

namespace socnav::baselines {

struct OrcaPolicyParams {
  double lookahead = 1.0;         // m, > 0: carrot distance down the global path
  double safety_margin = 0.05;    // m, >= 0: added to the robot's radius
  double heading_gain = 2.0;      // 1/s, > 0: w = gain * heading error (clipped to w_max)
  double time_horizon = 3.0;      // s, ORCA agent-agent
  double time_horizon_obst = 1.0; // s, ORCA agent-obstacle

  Status Validate() const;
  static Result<OrcaPolicyParams> FromJson(const nlohmann::json& j);
};

class OrcaPolicy : public eval::Policy {
 public:
  explicit OrcaPolicy(const OrcaPolicyParams& params = {});
  std::string Name() const override { return "orca"; }
  void BeginEpisode(const env::NavEnv& env) override;
  env::Action Act(const env::NavEnv& env) override;

 private:
  OrcaPolicyParams params_;
  const layout::Layout* layout_ = nullptr;
  std::unique_ptr<ped::OrcaObstacles> obstacles_;
  geom::Vec2 last_velocity_ = geom::Vec2::Zero();
};

}  // namespace socnav::baselines
