// JobValidator: checks job specs with the worker's own validators (socnav::rl::ValidateTrainJob,
// socnav::eval::ValidateEvalJob), which know the SAC and environment options the daemon passes through.
//
// The daemon links neither torch nor the simulator, so it keeps one `socnav-worker validate` process that
// reads a job spec per line on stdin and answers {"ok": true} or {"ok": false, "error": "..."} per line on
// stdout. The process is started on first use and restarted if it dies. Thread-safe (calls are serialised).
#pragma once

#include <sys/types.h>

#include <mutex>
#include <string>

#include <nlohmann/json.hpp>

#include "core/base/status.h"

namespace socnav::server {

class JobValidator {
 public:
  explicit JobValidator(std::string worker_path);
  ~JobValidator();

  // OK, or the validator's error ("sac.batch_size: ..."). When no worker can be run at all the spec passes
  // (the daemon's own checks still hold) and `available()` turns false.
  Status Validate(const nlohmann::json& job_spec);
  bool available() const { return available_; }

 private:
  bool StartLocked();
  void StopLocked();

  std::string worker_path_;
  std::mutex mutex_;
  pid_t pid_ = -1;
  int to_child_ = -1, from_child_ = -1;
  std::string buffer_;
  bool available_ = true;
};

}  // namespace socnav::server
