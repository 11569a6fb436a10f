#include "server/scheduler.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <stdexcept>

namespace socnav::server {

namespace {
std::chrono::milliseconds Ms(double seconds) {
  return std::chrono::milliseconds(static_cast<int64_t>(seconds * 1000.0));
}
}  // namespace

Scheduler::Scheduler(Store& store, Executor& executor, const ServerOptions& options, std::string server_url)
    : store_(store), executor_(executor), options_(options), server_url_(std::move(server_url)) {}

Scheduler::~Scheduler() { Stop(); }

std::string Scheduler::NewLease() {
  // The attempt's secret: it alone authorises the worker's calls (claim, heartbeat, metrics, artifacts,
  // result), so it must not be guessable: 128 bits from the kernel's generator.
  unsigned char bytes[16];
  size_t got = 0;
  if (FILE* f = std::fopen("/dev/urandom", "rbe")) {
    got = std::fread(bytes, 1, sizeof bytes, f);
    std::fclose(f);
  }
  if (got != sizeof bytes) throw std::runtime_error("cannot read /dev/urandom for an attempt secret");
  char buf[40];
  for (size_t i = 0; i < sizeof bytes; ++i) std::snprintf(buf + 2 * i, 3, "%02x", bytes[i]);
  ++lease_counter_;
  return buf;
}

void Scheduler::RecoverOrphans() {
  for (const JobRow& job : store_.JobsInState("running")) {
    // A Slurm job of the current attempt that still runs or waits keeps its lease: its worker goes on.
    if (!job.slurm.empty() && job.slurm.back().value("attempt", 0) == job.attempts &&
        executor_.Adopt(job.id, JobName(job.id), job.lease, job.slurm.back().value("job_id", ""))) {
      store_.Heartbeat(job.id, job.lease, job.progress, job.message, Now() + options_.lease_timeout_s);
      RecordEngineUpdates();
      AppendJobLog(store_.LogPath(job.id),
                   "socnavd: restarted; adopted Slurm job " + job.slurm.back().value("job_id", "") + "\n");
      std::cerr << "socnavd: adopted " << JobName(job.id) << " (Slurm job " << job.slurm.back().value("job_id", "")
                << ")\n";
      continue;
    }
    if (job.pid > 0) KillOrphanWorker(job.pid, JobName(job.id), Ms(options_.kill_grace_s));
    const std::string next = store_.EndAttemptWithoutResult(job.id, job.lease, "daemon restarted during the attempt",
                                                            false, options_.max_failures, 0, Now());
    ++counters_.attempts_requeued;
    std::cerr << "socnavd: recovered " << JobName(job.id) << " (was running) -> " << next << "\n";
  }
}

void Scheduler::RecordEngineUpdates() {
  for (const EngineJob& e : executor_.EngineUpdates()) {
    store_.RecordSlurmJob(e.job_id, {{"job_id", e.engine_id}, {"state", e.state}, {"reason", e.reason},
                                     {"node", e.node}});
  }
}

void Scheduler::Start() {
  stop_ = false;
  thread_ = std::thread([this] { Loop(); });
}

void Scheduler::Stop() {
  {
    std::lock_guard lock(mutex_);
    if (stop_ && !thread_.joinable()) return;
    stop_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void Scheduler::Wake() {
  {
    std::lock_guard lock(mutex_);
    wake_ = true;
  }
  cv_.notify_all();
}

void Scheduler::Loop() {
  while (true) {
    {
      std::unique_lock lock(mutex_);
      cv_.wait_for(lock, std::chrono::milliseconds(200), [this] { return wake_ || stop_; });
      wake_ = false;
      if (stop_) break;
    }
    try {
      Tick();
    } catch (const std::exception& e) {
      // A failing disk fails every tick: record it for /healthz, say it once per 10 s.
      store_.RecordFault(std::string("scheduler: ") + e.what());
      const std::string line = log_limiter_.Filter(e.what(), std::string("socnavd: scheduler: ") + e.what());
      if (!line.empty()) std::cerr << line << std::endl;
    }
  }
  // The workers must not outlive the thread that started them (their parent-death signal is tied to it).
  executor_.Shutdown(Ms(options_.kill_grace_s));
  for (const JobRow& job : store_.JobsInState("running")) {
    if (job.pid > 0) {
      store_.EndAttemptWithoutResult(job.id, job.lease, "daemon stopped during the attempt", false,
                                     options_.max_failures, 0, Now());
    }
  }
}

void Scheduler::Tick() {
  const double now = Now();
  // (1) Ended workers. Each is removed from the list only once recorded, so a failed write is retried.
  for (ExitReport& exit : executor_.Poll()) exits_.push_back(std::move(exit));
  while (!exits_.empty()) {
    try {
      HandleExit(exits_.front(), now);
    } catch (const SqliteError& e) {
      // A full disk must not leave the job "running" with no worker: the reserve is given up to record it.
      if (!store_.ReleaseReserve()) throw;
      std::cerr << "socnavd: " << e.what() << ": released the data folder's space reserve to record job states"
                << std::endl;
      HandleExit(exits_.front(), now);
    }
    exits_.erase(exits_.begin());
  }
  RecordEngineUpdates();
  // (2) Expired leases, (3) cancels.
  for (const JobRow& job : store_.JobsInState("running")) {
    const bool local = executor_.Runs(job.id, job.lease);
    // A worker the cluster engine has not started yet cannot claim: its start timeout begins when it starts.
    const std::string waiting = local ? executor_.WaitingFor(job.id) : "";
    if (!waiting.empty() && !job.cancel_requested) {
      held_.insert(job.id);
      if (job.lease_expires - now < options_.start_timeout_s / 2 || job.message != waiting) {
        store_.Heartbeat(job.id, job.lease, job.progress, waiting, now + options_.start_timeout_s);
      }
      continue;
    }
    if (held_.erase(job.id) > 0 && local) {
      // Released by the engine just now: the whole start timeout from here.
      store_.Heartbeat(job.id, job.lease, job.progress, "started on Slurm", now + options_.start_timeout_s);
      continue;
    }
    if (job.lease_expires < now) {
      if (local) {
        if (expired_.insert(job.id).second) executor_.Terminate(job.id, std::chrono::milliseconds(2000));
      } else {
        const std::string next = store_.EndAttemptWithoutResult(job.id, job.lease, "lease expired (no heartbeat)",
                                                                !job.cancel_requested, options_.max_failures,
                                                                options_.retry_backoff_s, now);
        ++counters_.attempts_lost;
        AppendJobLog(store_.LogPath(job.id), "socnavd: lease expired -> " + next + "\n");
      }
    } else if (job.cancel_requested && local && cancelling_.insert(job.id).second) {
      executor_.Terminate(job.id, Ms(options_.kill_grace_s));
    }
  }
  // (4) Dependencies.
  store_.PromotePending();
  // (5) Start what fits, unless the data folder is nearly full: an attempt started now would only fail.
  const Store::Health health = store_.GetHealth();
  const bool low_disk = health.free_bytes >= 0 &&
                        static_cast<double>(health.free_bytes) < options_.min_free_disk_mib * 1048576.0;
  if (low_disk != low_disk_) {
    std::cerr << "socnavd: " << (low_disk ? "data folder nearly full (" + std::to_string(health.free_bytes >> 20) +
                                                " MiB free): no new attempts start"
                                          : std::string("data folder has space again: attempts start"))
              << std::endl;
    low_disk_ = low_disk;
    if (!low_disk) store_.RestoreReserve();
  }
  const int free_slots = low_disk ? 0 : executor_.Capacity() - executor_.Running();
  if (free_slots > 0) {
    for (const JobRow& job : store_.ReadyJobs(free_slots, now)) {
      const std::string lease = NewLease();
      if (!store_.StartAttempt(job.id, lease, now + options_.start_timeout_s, now)) continue;
      ++counters_.attempts_started;
      std::error_code ec;
      std::filesystem::create_directories(store_.WorkDir(job.id), ec);
      // Workers get their attempt's secret, never the user token.
      LaunchRequest r{job.id, JobName(job.id), lease, server_url_, "", store_.WorkDir(job.id),
                      store_.LogPath(job.id), job.kind};
      int64_t pid = 0;
      AppendJobLog(store_.LogPath(job.id), "socnavd: starting attempt " + std::to_string(job.attempts + 1) + " of " +
                                               JobName(job.id) + "\n");
      if (Status s = executor_.Launch(r, &pid); !s.ok()) {
        store_.EndAttemptWithoutResult(job.id, lease, "cannot start worker: " + s.message(), true,
                                       options_.max_failures, options_.retry_backoff_s, now);
        ++counters_.attempts_lost;
        continue;
      }
      store_.SetPid(job.id, lease, pid);
    }
  }
  RecordEngineUpdates();
  running_ = executor_.Running();
  if (now >= next_sweep_) {
    // Every 30 s, or sooner for a short retention, so that a file outlives its retention by little.
    auto period = [](double retention) { return retention < 0 ? 30.0 : std::clamp(retention, 1.0, 30.0); };
    next_sweep_ = now + std::min(period(options_.work_retention_s), period(options_.checkpoint_retention_s));
    SweepWorkDirs(now);
    SweepCheckpoints(now);
  }
}

void Scheduler::HandleExit(const ExitReport& exit, double now) {
  auto job = store_.GetJob(exit.job_id);
  const bool expired = expired_.count(exit.job_id) > 0;
  if (job && job->state == "running" && job->lease == exit.lease) {
    const std::string reason = expired ? "lease expired (no heartbeat); worker stopped, " + exit.how
                                       : "worker ended (" + exit.how + ") without reporting a result";
    const bool lost = !job->cancel_requested;
    const std::string next = store_.EndAttemptWithoutResult(job->id, exit.lease, reason, lost, options_.max_failures,
                                                            options_.retry_backoff_s, now);
    if (lost) ++counters_.attempts_lost;
    AppendJobLog(store_.LogPath(job->id), "socnavd: " + reason + " -> " + next + "\n");
  }
  expired_.erase(exit.job_id);
  cancelling_.erase(exit.job_id);
}

void Scheduler::SweepWorkDirs(double now) {
  if (options_.work_retention_s < 0) return;
  std::error_code ec;
  const std::filesystem::path work = std::filesystem::path(store_.data_dir()) / "work";
  std::vector<std::filesystem::path> dirs;
  for (const auto& entry : std::filesystem::directory_iterator(work, ec)) dirs.push_back(entry.path());
  for (const auto& dir : dirs) {
    const auto id = ParseId(dir.filename().string(), "job");
    if (!id) continue;
    const auto job = store_.GetJob(*id);
    // A job that is gone, or finished long enough ago: its checkpoint (if kept) is among the artifacts.
    const bool finished = !job || (job->finished_at && (job->state == "succeeded" || job->state == "failed" ||
                                                        job->state == "cancelled"));
    if (finished && (!job || *job->finished_at + options_.work_retention_s <= now)) {
      std::filesystem::remove_all(dir, ec);
    }
  }
}

void Scheduler::SweepCheckpoints(double now) {
  if (options_.checkpoint_retention_s < 0) return;
  for (const auto& [job_id, artifact] : store_.TakeSucceededCheckpoints(now - options_.checkpoint_retention_s)) {
    std::error_code ec;
    std::filesystem::remove(artifact.path, ec);
    AppendJobLog(store_.LogPath(job_id), "socnavd: checkpoint deleted (" + std::to_string(artifact.bytes) +
                                             " bytes; the job succeeded, --checkpoint-retention)\n");
  }
}

}  // namespace socnav::server
