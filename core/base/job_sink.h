// JobSink: where a running job's outputs go.
//
// A job (training, evaluation) is executed by core code that knows nothing of files versus HTTP; the worker
// gives it a sink: files under --out when run standalone, the daemon when run for the server. Implementations
// must be callable from the job's thread; they may block briefly (e.g. an HTTP round trip).
#pragma once

#include <algorithm>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "core/base/status.h"

namespace socnav {

// The machine's cores (at least 1): what a job alone may use, and the daemon's default parallelism.
inline int MachineCores() { return std::max(1, static_cast<int>(std::thread::hardware_concurrency())); }

class JobSink {
 public:
  virtual ~JobSink() = default;

  // Fraction done in [0, 1] and a short human line ("step 12000/200000, return 0.41").
  virtual void Progress(double fraction, const std::string& message) = 0;

  // A batch of metric points, a JSON array of objects:
  //   {"series": "train/return" | "eval/success_rate" | "eval/return" | "loss/critic" | ...,
  //    "step": <environment steps>, "value": <number>, "wall_time": <seconds since job start>}
  // A sink that returns OK has made the batch durable (for the server: acknowledged and stored).
  virtual Status Metrics(const nlohmann::json& batch) = 0;

  // A file the job produced (checkpoint, exported policy, recorded episode, result table), by a stable name
  // such as "policy.pt" or "episodes/WALLS-H-6-run0-ep3.json". The file stays valid after the call.
  virtual Status Artifact(const std::string& name, const std::string& local_path) = 0;

  // One line of the job's log.
  virtual void Log(const std::string& line) = 0;

  // True once the job has been asked to stop (SIGTERM, or the server cancelled it). A job checks it often,
  // writes a checkpoint and returns.
  virtual bool StopRequested() = 0;

  // A folder private to this job where it keeps checkpoints between attempts; a retried job finds there what
  // its previous attempt wrote.
  virtual std::string WorkDir() = 0;

  // Cores the job may use now (>= 1; it may change while the job runs). A training with more than one runs
  // the two critics of its SAC update side by side, with bit-identical results.
  virtual int Cpus() { return 1; }
};

}  // namespace socnav
