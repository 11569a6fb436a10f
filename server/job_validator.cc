#include "server/job_validator.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <iostream>

namespace socnav::server {

JobValidator::JobValidator(std::string worker_path) : worker_path_(std::move(worker_path)) {}

JobValidator::~JobValidator() {
  std::lock_guard lock(mutex_);
  StopLocked();
}

bool JobValidator::StartLocked() {
  if (access(worker_path_.c_str(), X_OK) != 0) return false;
  int in[2], out[2];
  if (pipe2(in, O_CLOEXEC) != 0) return false;
  if (pipe2(out, O_CLOEXEC) != 0) {
    close(in[0]);
    close(in[1]);
    return false;
  }
  std::string path = worker_path_, cmd = "validate";
  char* argv[] = {path.data(), cmd.data(), nullptr};
  const pid_t pid = fork();
  if (pid < 0) return false;
  if (pid == 0) {
    setpgid(0, 0);
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    dup2(in[0], 0);
    dup2(out[1], 1);
    // The validator lives as long as the daemon: an inherited descriptor (an upload being written) would keep
    // a replaced checkpoint's disk space for that long.
    close_range(3, ~0U, 0);
    execv(argv[0], argv);
    _exit(127);
  }
  close(in[0]);
  close(out[1]);
  pid_ = pid;
  to_child_ = in[1];
  from_child_ = out[0];
  buffer_.clear();
  return true;
}

void JobValidator::StopLocked() {
  if (pid_ <= 0) return;
  close(to_child_);
  close(from_child_);
  kill(pid_, SIGKILL);
  waitpid(pid_, nullptr, 0);
  pid_ = -1;
  to_child_ = from_child_ = -1;
}

Status JobValidator::Validate(const nlohmann::json& job_spec) {
  std::lock_guard lock(mutex_);
  for (int attempt = 0; attempt < 2; ++attempt) {
    if (pid_ <= 0 && !StartLocked()) {
      available_ = false;
      return Status::Ok();
    }
    available_ = true;
    const std::string line = job_spec.dump() + "\n";
    bool ok = true;
    for (size_t done = 0; ok && done < line.size();) {
      const ssize_t n = write(to_child_, line.data() + done, line.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) ok = false; else done += static_cast<size_t>(n);
    }
    // A validator loads layouts on first use: allow it time, but never hang a request forever.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    size_t nl;
    while (ok && (nl = buffer_.find('\n')) == std::string::npos) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) {
        ok = false;
        break;
      }
      pollfd p{from_child_, POLLIN, 0};
      const int r = poll(&p, 1, static_cast<int>(left.count()));
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) {
        ok = false;
        break;
      }
      char buf[4096];
      const ssize_t n = read(from_child_, buf, sizeof buf);
      if (n <= 0) ok = false; else buffer_.append(buf, static_cast<size_t>(n));
    }
    if (!ok) {
      StopLocked();
      continue;
    }
    nl = buffer_.find('\n');
    const std::string reply = buffer_.substr(0, nl);
    buffer_.erase(0, nl + 1);
    try {
      const auto j = nlohmann::json::parse(reply);
      if (j.value("ok", false)) return Status::Ok();
      return Status::Error(j.value("error", std::string("invalid job spec")));
    } catch (const std::exception&) {
      StopLocked();
    }
  }
  std::cerr << "socnavd: job validator (" << worker_path_ << " validate) is not answering; skipped\n";
  return Status::Ok();
}

}  // namespace socnav::server
