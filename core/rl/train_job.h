// Training jobs: SAC on the navigation POMDP, run from a job spec (docs/jobs.md, "Train").
//
// No torch in this header: the worker includes it. Everything torch-related lives in core/rl's .cc files.
#pragma once

#include <nlohmann/json.hpp>

#include "core/base/job_sink.h"
#include "core/base/status.h"

namespace socnav::rl {

// Checks a train spec without running anything: every key known, every value in range, every layout
// loadable. The error names the offending field ("sac.batch_size: must be in [1, 65536], got 0").
Status ValidateTrainJob(const nlohmann::json& spec);

// Runs a training job to completion, resuming from sink.WorkDir()/checkpoint when one exists.
// Reports metrics and progress to `sink`, writes the artifacts "policy.json" (weights for the fast C++ actor),
// "policy.pt" (TorchScript actor), "policy_weights.pt" (torch::save of the actor module) and "checkpoint".
// Returns OK when env_steps were reached. When sink.StopRequested() turns true the job writes a checkpoint
// and returns an error whose message starts with "stopped"; a later call with the same spec and work folder
// continues from there, and (1 torch thread, same seed) ends with the same weights as an uninterrupted run.
// Blocks; not reentrant for the same work folder.
Status RunTrainJob(const nlohmann::json& spec, JobSink& sink);

}  // namespace socnav::rl
