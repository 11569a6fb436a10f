#include "worker/jobs.h"

#ifdef SOCNAV_WORKER_HAS_TRAIN
#include "core/rl/train_job.h"
#endif
#ifdef SOCNAV_WORKER_HAS_EVAL
#include "core/eval/eval_job.h"
#endif

namespace socnav::worker {

namespace {

std::string KindOf(const nlohmann::json& spec) {
  if (!spec.is_object()) return "";
  auto it = spec.find("kind");
  return it != spec.end() && it->is_string() ? it->get<std::string>() : "";
}

JobOutcome FromStatus(const Status& s) {
  JobOutcome o;
  if (s.ok()) {
    o.kind = JobOutcome::kSucceeded;
  } else {
    // The job functions end an interrupted run with an error starting "stopped" (after a checkpoint).
    o.kind = s.message().rfind("stopped", 0) == 0 ? JobOutcome::kStopped : JobOutcome::kFailed;
    o.error = s.message();
  }
  return o;
}

}  // namespace

bool CanRun(const std::string& kind) {
#ifdef SOCNAV_WORKER_HAS_TRAIN
  if (kind == "train") return true;
#endif
#ifdef SOCNAV_WORKER_HAS_EVAL
  if (kind == "eval") return true;
#endif
  return false;
}

Status ValidateJob(const nlohmann::json& spec) {
  const std::string kind = KindOf(spec);
  if (kind != "train" && kind != "eval") return Status::Error("kind: expected \"train\" or \"eval\"");
  if (!CanRun(kind)) {
    return Status::Error("kind: this socnav-worker was built without " + kind + " jobs (its library was missing)");
  }
  try {
#ifdef SOCNAV_WORKER_HAS_TRAIN
    if (kind == "train") return rl::ValidateTrainJob(spec);
#endif
#ifdef SOCNAV_WORKER_HAS_EVAL
    if (kind == "eval") return eval::ValidateEvalJob(spec);
#endif
  } catch (const std::exception& e) {
    return Status::Error(std::string("spec: ") + e.what());
  }
  return Status::Error("kind: unavailable");
}

JobOutcome RunJob(const nlohmann::json& spec, JobSink& sink) {
  const std::string kind = KindOf(spec);
  try {
#ifdef SOCNAV_WORKER_HAS_TRAIN
    if (kind == "train") return FromStatus(rl::RunTrainJob(spec, sink));
#endif
#ifdef SOCNAV_WORKER_HAS_EVAL
    if (kind == "eval") {
      auto r = eval::RunEvalJob(spec, sink);
      if (!r.ok()) return FromStatus(r.status());
      JobOutcome o;
      o.kind = JobOutcome::kSucceeded;
      o.result = *r;
      return o;
    }
#endif
  } catch (const std::exception& e) {
    return {JobOutcome::kFailed, std::string("job threw: ") + e.what(), nullptr};
  }
  return {JobOutcome::kFailed, "kind: this socnav-worker cannot run \"" + kind + "\" jobs", nullptr};
}

}  // namespace socnav::worker
