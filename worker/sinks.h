// The worker's two JobSinks: files under --out (standalone) and the daemon over HTTP (serve mode).
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <fstream>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include <httplib.h>

#include "core/base/job_sink.h"
#include "worker/progress.h"

namespace socnav::worker {

// Set by SIGTERM / SIGINT; every sink's StopRequested() reads it.
extern std::atomic<bool> g_stop_signal;

// Standalone: OUT/metrics.jsonl (one point per line, fsync'ed per batch), OUT/log.txt, artifacts copied to
// OUT/NAME, checkpoints in OUT/work (running the same command again resumes from there).
class FileSink : public JobSink {
 public:
  // `cpus`: cores the job may use; 0: the machine's.
  FileSink(const std::string& out_dir, ProgressDisplay& display, int cpus = 0);
  void Progress(double fraction, const std::string& message) override;
  Status Metrics(const nlohmann::json& batch) override;
  Status Artifact(const std::string& name, const std::string& local_path) override;
  void Log(const std::string& line) override;
  bool StopRequested() override { return g_stop_signal.load(); }
  std::string WorkDir() override { return work_dir_; }
  // A standalone run is taken to have the machine (its cores, at least 1) unless told otherwise.
  int Cpus() override;

 private:
  std::string out_dir_, work_dir_;
  int cpus_ = 0;
  ProgressDisplay& display_;
  std::mutex mutex_;
  std::ofstream log_;
};

// A minimal HTTP client for the daemon: base URL, bearer token, lease header; retries connection failures
// and 5xx answers with backoff for up to `retry_window_s`. Thread-safe (one connection per call site).
class DaemonClient {
 public:
  DaemonClient(const std::string& server_url, std::string token);
  void set_lease(const std::string& lease) { lease_ = lease; }
  void set_retry_window(double seconds) { retry_window_s_ = seconds; }

  struct Reply {
    int status = 0;  // 0: no answer within the retry window
    std::string body;
    std::string error;
  };
  Reply Call(const std::string& method, const std::string& path, const std::string& body,
             const std::string& content_type = "application/json");
  // Streams GET path into a file; false with *error on failure. *status (if given) is the last HTTP
  // status, 0 when no answer came: a 4xx is final (the file is not there), 5xx or no answer may pass.
  bool Download(const std::string& path, const std::string& file, std::string* error, int* status = nullptr);
  // PUT path with the contents of `file`, read in chunks as they are sent (a checkpoint can be hundreds of MB:
  // neither a whole copy in memory nor a byte-wise read), retried like Call; an unreadable file is status 0.
  Reply PutFile(const std::string& path, const std::string& file, const std::string& content_type);

 private:
  httplib::Headers Headers() const;
  // Sends with `send` (on a fresh client each try) until an answer below 500 or the retry window's end; a
  // non-empty *local_error after a try (this side failed, e.g. reading the file) ends it at once with that.
  Reply Retry(const std::function<httplib::Result(httplib::Client&)>& send, const std::string* local_error = nullptr);
  std::string url_, token_, lease_;
  double retry_window_s_ = 30;
  // Set once a call found no daemon for a whole retry window: later calls try once, so that a worker whose
  // daemon died winds down in seconds instead of retrying every call.
  std::atomic<bool> unreachable_{false};
};

// The cores a claim or heartbeat answer grants ("cpus", at least 1), or `otherwise` when it names none.
int GrantedCpus(const nlohmann::json& reply, int otherwise);

// Serve mode: reports to the daemon. Metrics and artifacts return OK only once the daemon stored them. A
// heartbeat thread renews the lease, sends progress and learns of a cancel; a 409 (the attempt was
// superseded) makes StopRequested() true and every later call fail.
class HttpSink : public JobSink {
 public:
  // `cpus`: the claim's share of the daemon's cores; every heartbeat answer updates it. `max_artifact_bytes`:
  // the claim's upload limit (0: none known); a larger artifact is not sent, its error names both sizes.
  HttpSink(DaemonClient& client, std::string job, std::string work_dir, double heartbeat_interval_s, int cpus = 1,
           uint64_t max_artifact_bytes = 0);
  ~HttpSink() override;

  void Progress(double fraction, const std::string& message) override;
  Status Metrics(const nlohmann::json& batch) override;
  Status Artifact(const std::string& name, const std::string& local_path) override;
  void Log(const std::string& line) override;
  bool StopRequested() override { return g_stop_signal || cancel_ || lost_; }
  std::string WorkDir() override { return work_dir_; }
  int Cpus() override { return cpus_.load(); }

  void StopHeartbeat();
  void FlushLog();
  // Uploads WorkDir()/checkpoint when it changed since the last upload, so that a retried attempt (on any
  // host) resumes from it. The trainer replaces the file atomically (write + rename), so reading it is safe.
  // Called from the upload thread (never the heartbeat thread: a long upload must not cost the lease) and
  // once more after the job returned. From the upload thread (`paced`), a checkpoint is not sent sooner than
  // nine times the last upload's duration after it ended, so that uploads of a large replay buffer take at
  // most a tenth of the time; the final call is not paced.
  // Also what Artifact("checkpoint", WorkDir() + "/checkpoint") does. OK when nothing needed sending.
  Status SyncCheckpoint(bool paced = false);
  bool lost() const { return lost_; }
  bool cancelled() const { return cancel_; }

 private:
  void HeartbeatLoop();
  Status PutArtifact(const std::string& name, const std::string& local_path);
  Status Check(const DaemonClient::Reply& r, int expected, const std::string& what);

  DaemonClient& client_;
  std::string job_, work_dir_;
  double interval_s_;
  uint64_t max_artifact_bytes_;
  std::mutex mutex_;
  double fraction_ = 0;
  std::string message_;
  std::vector<std::string> log_lines_;
  std::mutex checkpoint_mutex_;
  std::string checkpoint_uploaded_;  // "mtime size" of the last uploaded checkpoint
  std::chrono::steady_clock::time_point next_upload_{};  // paced uploads wait until then
  std::atomic<bool> cancel_{false}, lost_{false}, stop_heartbeat_{false};
  std::atomic<int> cpus_{1};
  std::condition_variable cv_;
  std::thread heartbeat_;
  std::thread uploader_;  // SyncCheckpoint every heartbeat interval, apart from the heartbeats
};

}  // namespace socnav::worker
