#include "worker/sinks.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <functional>
#include <iostream>

namespace socnav::worker {

namespace fs = std::filesystem;

std::atomic<bool> g_stop_signal{false};

namespace {

// Copies src to dst through a temporary file and a rename, fsync'ed: dst is either old or complete.
Status CopyDurably(const std::string& src, const std::string& dst) {
  std::error_code ec;
  fs::create_directories(fs::path(dst).parent_path(), ec);
  const std::string tmp = dst + ".tmp";
  fs::copy_file(src, tmp, fs::copy_options::overwrite_existing, ec);
  if (ec) return Status::Error("copy " + src + " -> " + tmp + ": " + ec.message());
  const int fd = open(tmp.c_str(), O_RDONLY);
  if (fd >= 0) {
    fsync(fd);
    close(fd);
  }
  fs::rename(tmp, dst, ec);
  if (ec) return Status::Error("rename " + tmp + " -> " + dst + ": " + ec.message());
  return Status::Ok();
}

// "mtime size" of a file, "" when it is not there.
std::string FileStamp(const std::string& path) {
  std::error_code ec;
  const auto size = fs::file_size(path, ec);
  if (ec) return "";
  const auto mtime = fs::last_write_time(path, ec);
  if (ec) return "";
  return std::to_string(mtime.time_since_epoch().count()) + " " + std::to_string(size);
}

}  // namespace

FileSink::FileSink(const std::string& out_dir, ProgressDisplay& display, int cpus)
    : out_dir_(fs::absolute(out_dir).lexically_normal().string()), cpus_(cpus), display_(display) {
  work_dir_ = out_dir_ + "/work";
  fs::create_directories(work_dir_);
  log_.open(out_dir_ + "/log.txt", std::ios::app);
}

void FileSink::Progress(double fraction, const std::string& message) { display_.Update(fraction, message); }

Status FileSink::Metrics(const nlohmann::json& batch) {
  if (!batch.is_array()) return Status::Error("metrics: expected an array of points");
  std::string text;
  for (const auto& p : batch) text += p.dump() + "\n";
  std::lock_guard lock(mutex_);
  const std::string path = out_dir_ + "/metrics.jsonl";
  const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  if (fd < 0) return Status::Error("cannot open " + path);
  const ssize_t n = write(fd, text.data(), text.size());
  const bool ok = n == static_cast<ssize_t>(text.size()) && fsync(fd) == 0;
  close(fd);
  return ok ? Status::Ok() : Status::Error("cannot write " + path);
}

Status FileSink::Artifact(const std::string& name, const std::string& local_path) {
  if (name.empty() || name.find("..") != std::string::npos || name.front() == '/') {
    return Status::Error("artifact name \"" + name + "\" is not a relative path");
  }
  const std::string dst = out_dir_ + "/" + name;
  std::error_code ec;
  if (fs::exists(dst) && fs::equivalent(local_path, dst, ec)) return Status::Ok();
  return CopyDurably(local_path, dst);
}

int FileSink::Cpus() { return cpus_ > 0 ? cpus_ : MachineCores(); }

void FileSink::Log(const std::string& line) {
  {
    std::lock_guard lock(mutex_);
    log_ << line << "\n";
    log_.flush();
  }
  display_.Line(line);
}

DaemonClient::DaemonClient(const std::string& server_url, std::string token)
    : url_(server_url), token_(std::move(token)) {
  while (!url_.empty() && url_.back() == '/') url_.pop_back();
}

httplib::Headers DaemonClient::Headers() const {
  httplib::Headers h;
  if (!token_.empty()) h.emplace("Authorization", "Bearer " + token_);
  if (!lease_.empty()) h.emplace("X-Socnav-Lease", lease_);
  return h;
}

namespace {
bool r_answered(const DaemonClient::Reply& reply) { return reply.error.rfind("HTTP ", 0) == 0; }
}  // namespace

DaemonClient::Reply DaemonClient::Retry(const std::function<httplib::Result(httplib::Client&)>& send,
                                        const std::string* local_error) {
  // A stopping worker (SIGTERM, e.g. its daemon died) keeps retrying only briefly.
  const double window = unreachable_ ? 0.0 : g_stop_signal ? std::min(retry_window_s_, 3.0) : retry_window_s_;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(window);
  double backoff = 0.1;
  Reply reply;
  while (true) {
    httplib::Client cli(url_);
    cli.set_connection_timeout(5);
    cli.set_read_timeout(60);
    cli.set_write_timeout(60);
    httplib::Result r = send(cli);
    if (local_error && !local_error->empty()) {
      reply.error = *local_error;  // this side failed: nothing to retry, and the daemon is not to blame
      return reply;
    }
    if (r && r->status < 500) {
      unreachable_ = false;
      reply.status = r->status;
      reply.body = r->body;
      return reply;
    }
    reply.error = r ? "HTTP " + std::to_string(r->status) + ": " + r->body : "no answer (" + httplib::to_string(r.error()) + ")";
    if (std::chrono::steady_clock::now() + std::chrono::duration<double>(backoff) > deadline) break;
    std::this_thread::sleep_for(std::chrono::duration<double>(backoff));
    backoff = std::min(backoff * 2, 2.0);
  }
  if (!r_answered(reply)) unreachable_ = true;
  reply.status = 0;
  return reply;
}

DaemonClient::Reply DaemonClient::Call(const std::string& method, const std::string& path, const std::string& body,
                                       const std::string& content_type) {
  return Retry([&](httplib::Client& cli) {
    return method == "GET"   ? cli.Get(path, Headers())
           : method == "PUT" ? cli.Put(path, Headers(), body, content_type)
                             : cli.Post(path, Headers(), body, content_type);
  });
}

bool DaemonClient::Download(const std::string& path, const std::string& file, std::string* error, int* status_out) {
  std::error_code ec;
  fs::create_directories(fs::path(file).parent_path(), ec);
  const std::string tmp = file + ".download";
  for (int attempt = 0; attempt < 5; ++attempt) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    httplib::Client cli(url_);
    cli.set_connection_timeout(5);
    cli.set_read_timeout(120);
    int status = 0;
    auto r = cli.Get(path, Headers(),
                     [&](const httplib::Response& res) {
                       status = res.status;
                       return true;
                     },
                     [&](const char* data, size_t len) {
                       if (status == 200) out.write(data, static_cast<std::streamsize>(len));
                       return true;
                     });
    out.close();
    if (r && status == 200 && !out) {
      // This side's disk (full, or the folder unusable): not the daemon's answer, so not a 4xx either.
      *error = "cannot write " + tmp;
      if (status_out) *status_out = 0;
      return false;
    }
    if (status_out) *status_out = r ? status : 0;
    if (r && status == 200) {
      fs::rename(tmp, file, ec);
      if (!ec) return true;
      *error = "rename: " + ec.message();
      return false;
    }
    *error = r ? "HTTP " + std::to_string(status) + " for " + path : "no answer for " + path;
    if (r && status < 500) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(200 << attempt));
  }
  fs::remove(tmp, ec);
  return false;
}

DaemonClient::Reply DaemonClient::PutFile(const std::string& path, const std::string& file,
                                          const std::string& content_type) {
  Reply reply;
  const int fd = open(file.c_str(), O_RDONLY);
  struct stat st {};
  if (fd < 0 || fstat(fd, &st) != 0) {
    reply.error = "cannot read " + file + ": " + std::strerror(errno);
    if (fd >= 0) close(fd);
    return reply;
  }
  const size_t size = static_cast<size_t>(st.st_size);
  std::vector<char> chunk(1 << 20);
  std::string read_error;
  // The provider is asked for successive ranges; each is read from the file at its offset, so a retried
  // request starts over from the file, not from a copy.
  reply = Retry(
      [&](httplib::Client& cli) {
        return cli.Put(
            path, Headers(), size,
            [&](size_t offset, size_t length, httplib::DataSink& sink) {
              const ssize_t got = pread(fd, chunk.data(), std::min(length, chunk.size()), static_cast<off_t>(offset));
              if (got <= 0) {
                read_error = "cannot read " + file + " (changed size while sent?)";
                return false;
              }
              return sink.write(chunk.data(), static_cast<size_t>(got));
            },
            content_type);
      },
      &read_error);
  close(fd);
  return reply;
}

int GrantedCpus(const nlohmann::json& reply, int otherwise) {
  const auto it = reply.find("cpus");
  if (it == reply.end() || !it->is_number_integer()) return otherwise;
  return std::max(1, it->get<int>());
}

HttpSink::HttpSink(DaemonClient& client, std::string job, std::string work_dir, double heartbeat_interval_s, int cpus,
                   uint64_t max_artifact_bytes)
    : client_(client), job_(std::move(job)), work_dir_(std::move(work_dir)), interval_s_(heartbeat_interval_s),
      max_artifact_bytes_(max_artifact_bytes), cpus_(std::max(1, cpus)) {
  heartbeat_ = std::thread([this] { HeartbeatLoop(); });
  // Checkpoint uploads on a thread of their own: one can take minutes (a replay buffer of 600,000 transitions
  // is about 700 MB) and must not hold back the heartbeats that keep the lease.
  uploader_ = std::thread([this] {
    while (!stop_heartbeat_) {
      (void)SyncCheckpoint(/*paced=*/true);  // a failed upload is tried again after the pause
      std::unique_lock lock(mutex_);
      cv_.wait_for(lock, std::chrono::duration<double>(interval_s_), [this] { return stop_heartbeat_.load(); });
    }
  });
}

HttpSink::~HttpSink() { StopHeartbeat(); }

void HttpSink::StopHeartbeat() {
  stop_heartbeat_ = true;
  cv_.notify_all();
  if (heartbeat_.joinable()) heartbeat_.join();
  if (uploader_.joinable()) uploader_.join();
}

void HttpSink::HeartbeatLoop() {
  while (!stop_heartbeat_) {
    nlohmann::json body;
    {
      std::lock_guard lock(mutex_);
      body = {{"progress", fraction_}, {"message", message_}};
    }
    const auto r = client_.Call("POST", "/v1/jobs/" + job_ + "/heartbeat", body.dump());
    if (r.status == 409 || r.status == 404) {
      lost_ = true;
    } else if (r.status == 200) {
      try {
        const nlohmann::json reply = nlohmann::json::parse(r.body);
        if (reply.value("cancel", false)) cancel_ = true;
        cpus_ = GrantedCpus(reply, cpus_.load());
      } catch (...) {
      }
    }
    FlushLog();
    std::unique_lock lock(mutex_);
    cv_.wait_for(lock, std::chrono::duration<double>(interval_s_), [this] { return stop_heartbeat_.load(); });
  }
}

Status HttpSink::Check(const DaemonClient::Reply& r, int expected, const std::string& what) {
  if (r.status == expected) return Status::Ok();
  if (r.status == 409 || r.status == 404) {
    lost_ = true;
    return Status::Error(what + ": the daemon no longer leases this job to this worker");
  }
  return Status::Error(what + ": " + (r.status ? "HTTP " + std::to_string(r.status) + " " + r.body : r.error));
}

void HttpSink::Progress(double fraction, const std::string& message) {
  std::lock_guard lock(mutex_);
  fraction_ = fraction;
  message_ = message;
}

Status HttpSink::Metrics(const nlohmann::json& batch) {
  if (lost_) return Status::Error("metrics: lease lost");
  nlohmann::json body = {{"points", batch}};
  return Check(client_.Call("POST", "/v1/jobs/" + job_ + "/metrics", body.dump()), 200, "metrics");
}

Status HttpSink::PutArtifact(const std::string& name, const std::string& local_path) {
  if (lost_) return Status::Error("artifact " + name + ": lease lost");
  std::error_code ec;
  const uintmax_t bytes = std::filesystem::file_size(local_path, ec);
  if (!ec && max_artifact_bytes_ > 0 && bytes > max_artifact_bytes_) {
    return Status::Error("artifact " + name + ": " + std::to_string(bytes) + " bytes, over the daemon's limit of " +
                         std::to_string(max_artifact_bytes_) + " bytes an artifact (socnavd --max-artifact)");
  }
  return Check(client_.PutFile("/v1/jobs/" + job_ + "/artifacts/" + name, local_path, "application/octet-stream"), 201,
               "artifact " + name);
}

Status HttpSink::Artifact(const std::string& name, const std::string& local_path) {
  // The job's own checkpoint goes through SyncCheckpoint, which remembers what it sent: not sent again after.
  if (name == "checkpoint" && local_path == work_dir_ + "/checkpoint") return SyncCheckpoint();
  return PutArtifact(name, local_path);
}

Status HttpSink::SyncCheckpoint(bool paced) {
  if (lost_) return Status::Error("artifact checkpoint: lease lost");
  std::lock_guard lock(checkpoint_mutex_);
  if (paced && std::chrono::steady_clock::now() < next_upload_) return Status::Ok();
  const std::string path = work_dir_ + "/checkpoint";
  const std::string stamp = FileStamp(path);
  if (stamp.empty()) return paced ? Status::Ok() : Status::Error("artifact checkpoint: cannot read " + path);
  if (stamp == checkpoint_uploaded_) return Status::Ok();
  const auto start = std::chrono::steady_clock::now();
  Status s = PutArtifact("checkpoint", path);
  if (s.ok()) checkpoint_uploaded_ = stamp;
  const auto end = std::chrono::steady_clock::now();
  next_upload_ = end + 9 * (end - start);
  return s;
}

void HttpSink::Log(const std::string& line) {
  bool flush = false;
  {
    std::lock_guard lock(mutex_);
    log_lines_.push_back(line);
    flush = log_lines_.size() >= 200;
  }
  if (flush) FlushLog();
}

void HttpSink::FlushLog() {
  std::vector<std::string> lines;
  {
    std::lock_guard lock(mutex_);
    lines.swap(log_lines_);
  }
  if (lines.empty() || lost_) return;
  nlohmann::json body = {{"lines", lines}};
  client_.Call("POST", "/v1/jobs/" + job_ + "/log", body.dump());
}

}  // namespace socnav::worker
