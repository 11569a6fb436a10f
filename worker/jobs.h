// The job kinds this worker binary can run, dispatched on spec["kind"] ("train", "eval").
//
// Train jobs come from socnav_rl and eval jobs from socnav_eval; a worker built before those libraries exist
// reports the kind as unavailable instead of pretending to run it.
#pragma once

#include <nlohmann/json.hpp>

#include "core/base/job_sink.h"
#include "core/base/status.h"

namespace socnav::worker {

struct JobOutcome {
  enum Kind { kSucceeded, kFailed, kStopped } kind = kFailed;
  std::string error;                       // kFailed / kStopped: why
  nlohmann::json result = nullptr;         // kSucceeded eval jobs: the result table (docs/jobs.md)
};

// Checks a job spec without running it (the daemon's `validate` child uses this too).
Status ValidateJob(const nlohmann::json& spec);

// Runs a validated job to its end, a stop request or an error. Never throws.
JobOutcome RunJob(const nlohmann::json& spec, JobSink& sink);

// "train" when this binary can run train jobs, etc.
bool CanRun(const std::string& kind);

}  // namespace socnav::worker
