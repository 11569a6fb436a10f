// Evaluation jobs: a policy x cells (layout, pedestrian count) x runs x episodes on fixed episode seeds
// (docs/jobs.md, "Eval"). No torch: SAC policies run through the plain C++ actor of policy.json.
#pragma once

#include <nlohmann/json.hpp>

#include "core/base/job_sink.h"
#include "core/base/status.h"

namespace socnav::eval {

// Checks an eval spec without running it: every key known, values in range, layouts loadable, the policy
// file readable (type "sac") or the baseline registered (type "baseline"). Errors name the field.
Status ValidateEvalJob(const nlohmann::json& spec);

// Runs every episode of the spec and returns the result table (also written as WorkDir()/result.json and
// handed to sink.Artifact("result.json", ...)); recorded episodes go to sink.Artifact("episodes/NAME.json").
// Episode seeds depend only on (seed, layout, pedestrians, run, episode), never on the policy. Stops early
// with an error starting "stopped" when sink.StopRequested() turns true.
Result<nlohmann::json> RunEvalJob(const nlohmann::json& spec, JobSink& sink);

}  // namespace socnav::eval
