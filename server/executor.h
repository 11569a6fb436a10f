// Executors run a job's worker somewhere; the scheduler talks to them through this interface only.
//
// The local executor starts `socnav-worker serve` processes on this machine. An executor for a cluster
// engine (Slurm: sbatch the same command line, scancel for Terminate, squeue/scontrol for Poll) fits the
// same interface: the worker always reports to the daemon over HTTP, so the executor only launches, stops
// and notices the end of a process. Calls come from the scheduler thread only.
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
  std::string lease;       // the attempt's lease token, handed to the worker through its environment
  std::string server_url;  // where the worker reports, e.g. "http://127.0.0.1:8080"
  std::string token;       // bearer token for the worker's calls ("" when auth is off)
  std::string work_dir;    // the job's private folder (checkpoints survive attempts there)
  std::string log_path;    // the worker's stdout and stderr are appended here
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
  // Stops every worker (daemon shutdown), waiting at most `grace` before killing them.
  virtual void Shutdown(std::chrono::milliseconds grace) = 0;
};

// Kills the process group of a worker that a previous daemon started (found by pid in the database after a
// restart), if that pid still is a socnav worker of this job: SIGTERM, then SIGKILL after `grace`.
void KillOrphanWorker(int64_t pid, const std::string& job_name, std::chrono::milliseconds grace);

}  // namespace socnav::server
