#include "server/scheduler.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>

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
  // Unpredictable enough that a stale worker cannot guess the next attempt's lease; not a secret otherwise.
  static thread_local std::mt19937_64 rng{std::random_device{}()};
  char buf[40];
  std::snprintf(buf, sizeof buf, "%016llx%04llx", static_cast<unsigned long long>(rng()),
                static_cast<unsigned long long>(++lease_counter_ & 0xffff));
  return buf;
}

void Scheduler::RecoverOrphans() {
  for (const JobRow& job : store_.JobsInState("running")) {
    // A Slurm job of the current attempt that still runs or waits keeps its lease: its worker goes on.
    if (!job.slurm.empty() && job.slurm.back().value("attempt", 0) == job.attempts &&
        executor_.Adopt(job.id, JobName(job.id), job.lease, job.slurm.back().value("job_id", ""))) {
      store_.Heartbeat(job.id, job.lease, job.progress, job.message, Now() + options_.lease_timeout_s);
      RecordEngineUpdates();
      std::ofstream(store_.LogPath(job.id), std::ios::app)
          << "socnavd: restarted; adopted Slurm job " << job.slurm.back().value("job_id", "") << "\n";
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
      std::cerr << "socnavd: scheduler: " << e.what() << "\n";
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
  // (1) Ended workers.
  for (const ExitReport& exit : executor_.Poll()) {
    auto job = store_.GetJob(exit.job_id);
    const bool expired = expired_.erase(exit.job_id) > 0;
    cancelling_.erase(exit.job_id);
    if (!job || job->state != "running" || job->lease != exit.lease) continue;  // reported its result
    const std::string reason = expired ? "lease expired (no heartbeat); worker stopped, " + exit.how
                                       : "worker ended (" + exit.how + ") without reporting a result";
    const bool lost = !job->cancel_requested;
    const std::string next = store_.EndAttemptWithoutResult(job->id, exit.lease, reason, lost, options_.max_failures,
                                                            options_.retry_backoff_s, now);
    if (lost) ++counters_.attempts_lost;
    std::ofstream(store_.LogPath(job->id), std::ios::app) << "socnavd: " << reason << " -> " << next << "\n";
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
        std::ofstream(store_.LogPath(job.id), std::ios::app) << "socnavd: lease expired -> " << next << "\n";
      }
    } else if (job.cancel_requested && local && cancelling_.insert(job.id).second) {
      executor_.Terminate(job.id, Ms(options_.kill_grace_s));
    }
  }
  // (4) Dependencies.
  store_.PromotePending();
  // (5) Start what fits.
  const int free_slots = executor_.Capacity() - executor_.Running();
  if (free_slots > 0) {
    for (const JobRow& job : store_.ReadyJobs(free_slots, now)) {
      const std::string lease = NewLease();
      if (!store_.StartAttempt(job.id, lease, now + options_.start_timeout_s, now)) continue;
      ++counters_.attempts_started;
      std::error_code ec;
      std::filesystem::create_directories(store_.WorkDir(job.id), ec);
      LaunchRequest r{job.id, JobName(job.id), lease, server_url_, options_.token, store_.WorkDir(job.id),
                      store_.LogPath(job.id), job.kind};
      int64_t pid = 0;
      std::ofstream(store_.LogPath(job.id), std::ios::app)
          << "socnavd: starting attempt " << job.attempts + 1 << " of " << JobName(job.id) << "\n";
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
}

}  // namespace socnav::server
