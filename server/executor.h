// Executors run a job's worker somewhere; the scheduler talks to them through this interface only.
//
// The local executor starts `socnav-worker serve` processes on this machine; the Slurm executor submits the
// same command line as a batch job (sbatch), stops it with scancel and notices its end with squeue. The
// worker always reports to the daemon over HTTP, so an executor only launches, stops and notices the end of
// a worker. Calls come from the scheduler thread only, except Health() (any thread).
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "core/base/status.h"

namespace socnav::server {

struct LaunchRequest {
  int64_t job_id = 0;
  std::string job_name;    // "job-000003"
  std::string lease;       // the attempt's secret: authorises its worker's calls; handed over in the environment
  std::string server_url;  // where the worker reports, e.g. "http://127.0.0.1:8080"
  std::string token;       // unused by worker calls (they need only the lease); kept for executors that pass it
  std::string work_dir;    // the job's private folder (checkpoints survive attempts there)
  std::string log_path;    // the worker's stdout and stderr are appended here
  std::string kind;        // "train" | "eval" (a cluster engine may give each its own time limit)
};

// A worker as a cluster engine sees it (Slurm: one batch job).
struct EngineJob {
  int64_t job_id = 0;     // the socnav job
  std::string engine_id;  // the engine's id for it (Slurm job id)
  std::string state;      // the engine's state: PENDING, RUNNING, COMPLETED, CANCELLED, NODE_FAIL, ...
  std::string reason;     // why it waits or why it ended (Resources, Priority, ...); "" when none
  std::string node;       // where it runs or ran; "" before it started
};

struct ExitReport {
  int64_t job_id = 0;
  std::string lease;
  std::string how;  // "exit code 1", "killed by signal 9"
  bool clean = false;  // exit code 0
};

class Executor {
 public:
  virtual ~Executor() = default;
  // How many workers may run at once.
  virtual int Capacity() const = 0;
  // Workers started and not yet reported by Poll.
  virtual int Running() const = 0;
  // Starts a worker for the job; returns its process id (or the engine's id) in *pid.
  virtual Status Launch(const LaunchRequest& request, int64_t* pid) = 0;
  // Asks the job's worker to stop (SIGTERM to its process group), and kills it (SIGKILL to the group) once
  // `grace` has passed without it ending. No-op for a job it does not run.
  virtual void Terminate(int64_t job_id, std::chrono::milliseconds grace) = 0;
  // Workers that ended since the last call. Also enforces the kill deadlines of Terminate.
  virtual std::vector<ExitReport> Poll() = 0;
  // True when the executor runs a worker for this job (attempt with this lease).
  virtual bool Runs(int64_t job_id, const std::string& lease) const = 0;
  // Stops every worker (daemon shutdown), waiting at most `grace` before killing them. An executor whose
  // workers outlive the daemon (Slurm) may leave them running, for the next daemon to Adopt.
  virtual void Shutdown(std::chrono::milliseconds grace) = 0;

  // "local" or "slurm".
  virtual std::string Name() const { return "local"; }
  // "" when the executor can start workers; otherwise what is wrong (e.g. the Slurm controller does not
  // answer). Thread-safe. An unhealthy executor reports Capacity() 0 and keeps retrying.
  virtual std::string Health() const { return ""; }
  // Engine state changes since the last call (new submissions included), for the job objects.
  virtual std::vector<EngineJob> EngineUpdates() { return {}; }
  // Non-empty while the engine holds a launched worker back (queued on Slurm): why, for the job's message.
  // The scheduler does not count such a wait against the start timeout.
  virtual std::string WaitingFor(int64_t job_id) const { return ""; }
  // After a daemon restart: takes over the worker a previous daemon launched for this attempt (`engine_id`
  // from the store). True when it still runs or waits and is now tracked (Poll reports its end); false when
  // it ended, is unknown, or is not this job's, and the caller requeues the job.
  virtual bool Adopt(int64_t job_id, const std::string& job_name, const std::string& lease,
                     const std::string& engine_id) {
    return false;
  }
};

// Kills the process group of a worker that a previous daemon started (found by pid in the database after a
// restart), if that pid still is a socnav worker of this job: SIGTERM, then SIGKILL after `grace`.
void KillOrphanWorker(int64_t pid, const std::string& job_name, std::chrono::milliseconds grace);

}  // namespace socnav::server
