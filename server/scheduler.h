// Scheduler: moves jobs through their states and keeps at most Capacity() workers running.
//
// One thread; each tick (every 200 ms, or at once after Wake()) it (1) collects ended workers: a job still
// running after its worker ended lost that attempt; (2) ends attempts whose lease expired (no heartbeat),
// stopping their worker; (3) stops the workers of jobs asked to cancel; (4) queues pending jobs whose
// dependencies succeeded; (5) starts queued jobs while there is capacity. A lost attempt is retried with
// exponential backoff until max_failures attempts are lost; the retried job resumes from the last
// checkpoint artifact the daemon acknowledged.
#pragma once

#include <atomic>
#include <condition_variable>
#include <map>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "server/executor.h"
#include "server/logging.h"
#include "server/options.h"
#include "server/store.h"

namespace socnav::server {

struct SchedulerCounters {
  std::atomic<int64_t> attempts_started{0};
  std::atomic<int64_t> attempts_lost{0};      // crashes and expired leases
  std::atomic<int64_t> attempts_requeued{0};  // requeued without counting (restart, stop)
};

class Scheduler {
 public:
  // `server_url`: where workers report. Store and executor must outlive the scheduler.
  Scheduler(Store& store, Executor& executor, const ServerOptions& options, std::string server_url);
  ~Scheduler();

  // Before serving, after a restart: jobs the database holds as running belong to workers of the previous
  // daemon. A Slurm job of the current attempt that still runs or waits is adopted (its worker keeps its
  // lease); other workers are stopped (if still there) and their jobs requeued, keeping their checkpoints.
  void RecoverOrphans();

  void Start();
  // Stops the thread and every worker (their jobs are requeued by the next start).
  void Stop();
  void Wake();

  const SchedulerCounters& counters() const { return counters_; }
  int running() const { return running_.load(); }
  const Executor& executor() const { return executor_; }

 private:
  void Loop();
  void Tick();
  void RecordEngineUpdates();
  // Ends the attempt of a worker that ended; throws when the store cannot be written (kept for the next tick).
  void HandleExit(const ExitReport& exit, double now);
  // Deletes the work folders of jobs finished longer than work_retention_s ago.
  void SweepWorkDirs(double now);
  // Deletes the checkpoint artifacts of jobs that succeeded longer than checkpoint_retention_s ago.
  void SweepCheckpoints(double now);
  std::string NewLease();

  Store& store_;
  Executor& executor_;
  const ServerOptions options_;
  const std::string server_url_;
  SchedulerCounters counters_;
  std::atomic<int> running_{0};
  std::set<int64_t> expired_;    // jobs whose worker is being stopped because its lease expired
  std::set<int64_t> cancelling_; // jobs whose worker got SIGTERM for a cancel
  std::set<int64_t> held_;       // jobs the executor's engine held back (queued on Slurm) at the last tick
  std::mutex mutex_;
  std::condition_variable cv_;
  bool wake_ = false;
  bool stop_ = false;
  std::thread thread_;
  uint64_t lease_counter_ = 0;
  std::vector<ExitReport> exits_;  // ended workers not yet recorded (the store may have failed a write)
  RateLimiter log_limiter_;
  double next_sweep_ = 0;
  bool low_disk_ = false;
};

}  // namespace socnav::server
