// Policy: what drives the robot in an evaluation: a trained SAC actor or a baseline (ROS-NAV analogue, ORCA).
//
// A policy sees the environment read-only (observation, lidar, pose, goal, global path, layout) and returns
// one action per step. One Policy object drives one episode at a time; it is not shared between threads.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.h"
#include "core/env/env.h"

namespace socnav::env { class NavEnv; }

namespace socnav::eval {

class Policy {
 public:
  virtual ~Policy() = default;
  // A short name for results and logs ("sac", "ros-nav").
  virtual std::string Name() const = 0;
  // Called after every env.Reset(), before the first Act(): drop per-episode state (costmaps, plans).
  virtual void BeginEpisode(const env::NavEnv& env) {}
  // The action for env's current state. env is not Done().
  virtual env::Action Act(const env::NavEnv& env) = 0;
  // Called once the episode has ended (env.Done()), e.g. to log per-episode diagnostics.
  virtual void EndEpisode(const env::NavEnv& env) {}
};

// Makes a fresh policy of one kind from its spec object (the eval spec's "policy" field, e.g.
// {"type": "baseline", "name": "ros-nav", "params": {...}}). Errors name the field.
using PolicyFactory = std::function<Result<std::unique_ptr<Policy>>(const nlohmann::json& policy_spec)>;

// Baselines are registered by name (the worker calls socnav::baselines' registration at start-up), because
// core/eval cannot depend on core/baselines (which implements this interface). Thread-safe. A second
// registration under the same name replaces the first.
void RegisterBaseline(const std::string& name, PolicyFactory factory);
std::vector<std::string> RegisteredBaselines();

// Builds the policy an eval spec names: {"type": "sac", "path": "policy.json"} or
// {"type": "baseline", "name": ...}. Errors name the field (prefix `path`).
Result<std::unique_ptr<Policy>> MakePolicy(const nlohmann::json& policy_spec, const std::string& path = "policy");

}  // namespace socnav::eval
