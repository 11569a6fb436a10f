// LocalExecutor: worker processes on this machine, each the leader of its own process group.
#pragma once

#include <map>
#include <string>

#include "server/executor.h"

namespace socnav::server {

class LocalExecutor : public Executor {
 public:
  // `worker_path`: the socnav-worker executable. `capacity` >= 1.
  LocalExecutor(std::string worker_path, int capacity);
  ~LocalExecutor() override;

  int Capacity() const override { return capacity_; }
  int Running() const override { return static_cast<int>(procs_.size()); }
  Status Launch(const LaunchRequest& request, int64_t* pid) override;
  void Terminate(int64_t job_id, std::chrono::milliseconds grace) override;
  std::vector<ExitReport> Poll() override;
  bool Runs(int64_t job_id, const std::string& lease) const override;
  void Shutdown(std::chrono::milliseconds grace) override;

 private:
  struct Proc {
    int pid = 0;
    std::string lease;
    bool terminating = false;
    std::chrono::steady_clock::time_point kill_at;
  };
  std::string worker_path_;
  int capacity_;
  std::map<int64_t, Proc> procs_;  // by job id
};

}  // namespace socnav::server
