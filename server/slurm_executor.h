// SlurmExecutor: every attempt is one Slurm batch job of one task that runs `socnav-worker serve` on a
// compute node, reporting to the daemon over HTTP like a local worker (no shared filesystem needed).
//
// Launch = sbatch (the script is only the worker's command line; the attempt's lease and the bearer token
// travel in the job's environment, never on a command line that ps or squeue show). Terminate = scancel of
// the batch step with SIGTERM (the worker checkpoints and reports), then SIGKILL and a full scancel after
// the grace. Poll = one squeue call for all tracked jobs, at most every poll_interval_s: a job in a final
// state (COMPLETED, FAILED, CANCELLED, NODE_FAIL, TIMEOUT, ...) or no longer known to Slurm is reported as
// ended, like a local exit. A job being stopped that Slurm does not end within the grace plus 10 s (its node
// died) is reported as ended anyway, so that a lost node costs at most one lease timeout.
//
// Slurm jobs outlive the daemon: Shutdown leaves them running and the next daemon Adopts them (their worker
// keeps its lease). When the controller does not answer, Health() says why, Capacity() is 0 (nothing is
// submitted), tracked jobs are kept, and the check is retried every poll interval.
#pragma once

#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "server/executor.h"
#include "server/options.h"

namespace socnav::server {

// The outcome of one Slurm command (exposed for tests and the start-up check).
struct ToolRun {
  int exit_code = -1;     // -1: could not run (missing, timed out, killed)
  std::string out, err;
  std::string problem;    // "" when it ran to an exit; otherwise why not ("sbatch not found in PATH")
};

class SlurmExecutor : public Executor {
 public:
  // `daemon_worker_path`: used on the nodes when options.worker_path is empty. `capacity`: Slurm jobs
  // submitted at once (running or pending in Slurm), >= 1.
  SlurmExecutor(SlurmOptions options, std::string daemon_worker_path, int capacity);

  // Start-up check. An error only for what retrying cannot fix: the Slurm commands are missing, or the
  // controller answers and the partition does not exist. An unreachable controller is not an error here:
  // Health() reports it and Poll retries.
  Status Check();

  int Capacity() const override;
  int Running() const override { return static_cast<int>(jobs_.size()); }
  Status Launch(const LaunchRequest& request, int64_t* pid) override;
  void Terminate(int64_t job_id, std::chrono::milliseconds grace) override;
  std::vector<ExitReport> Poll() override;
  bool Runs(int64_t job_id, const std::string& lease) const override;
  void Shutdown(std::chrono::milliseconds grace) override;
  std::string Name() const override { return "slurm"; }
  std::string Health() const override;
  std::vector<EngineJob> EngineUpdates() override;
  std::string WaitingFor(int64_t job_id) const override;
  bool Adopt(int64_t job_id, const std::string& job_name, const std::string& lease,
             const std::string& engine_id) override;

  // Runs a Slurm command (`tool` is "sbatch", "squeue", ...) with `env` added to the daemon's environment
  // and `input` on its stdin, killed after command_timeout_s.
  ToolRun RunTool(const std::string& tool, const std::vector<std::string>& args,
                  const std::vector<std::string>& env = {}, const std::string& input = "") const;

 private:
  struct Tracked {
    int64_t job_id = 0;  // the socnav job
    uint64_t order = 0;  // launch order: a job's newest attempt has the highest
    std::string lease;
    std::string slurm_id;
    std::string job_name;
    std::string state = "PENDING";
    std::string reason;
    std::string node;
    int missing = 0;  // consecutive squeue answers without it
    bool terminating = false;
    bool killed = false;
    std::chrono::steady_clock::time_point kill_at, give_up_at;
  };
  void SetHealth(const std::string& problem);
  // Refreshes the states of all tracked jobs; false when squeue failed (controller unreachable).
  bool Refresh();
  void Changed(const Tracked& t);
  // The job's newest tracked Slurm job (an older attempt's may still be ending), or nullptr.
  Tracked* Newest(int64_t job_id);
  const Tracked* Newest(int64_t job_id) const;
  static bool Final(const std::string& state);
  static std::string SlurmJobName(const std::string& job_name) { return "socnav-" + job_name; }

  const SlurmOptions options_;
  const std::string worker_path_;
  const int capacity_;
  std::map<std::string, Tracked> jobs_;  // by Slurm job id
  uint64_t launches_ = 0;
  std::vector<EngineJob> updates_;
  std::chrono::steady_clock::time_point next_poll_{};
  mutable std::mutex health_mutex_;
  std::string health_;
};

}  // namespace socnav::server
