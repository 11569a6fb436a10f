#include "server/local_executor.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

namespace socnav::server {

namespace {

// Reaps `pid` if it ended (after killing what is left of its group, while the zombie leader still holds the
// group id so that it cannot be reused). Returns true with a description when it ended.
bool ReapIfDone(int pid, std::string* how, bool* clean) {
  siginfo_t info{};
  if (waitid(P_PID, static_cast<id_t>(pid), &info, WEXITED | WNOHANG | WNOWAIT) != 0) {
    if (errno == ECHILD) {
      *how = "lost (not a child)";
      *clean = false;
      return true;
    }
    return false;
  }
  if (info.si_pid == 0) return false;
  kill(-pid, SIGKILL);  // anything the worker left behind in its group
  int status = 0;
  waitpid(pid, &status, 0);
  if (WIFEXITED(status)) {
    *how = "exit code " + std::to_string(WEXITSTATUS(status));
    *clean = WEXITSTATUS(status) == 0;
  } else if (WIFSIGNALED(status)) {
    *how = "killed by signal " + std::to_string(WTERMSIG(status));
    *clean = false;
  } else {
    *how = "ended";
    *clean = false;
  }
  return true;
}

}  // namespace

LocalExecutor::LocalExecutor(std::string worker_path, int capacity)
    : worker_path_(std::move(worker_path)), capacity_(capacity < 1 ? 1 : capacity) {}

LocalExecutor::~LocalExecutor() { Shutdown(std::chrono::milliseconds(2000)); }

Status LocalExecutor::Launch(const LaunchRequest& r, int64_t* pid_out) {
  if (access(worker_path_.c_str(), X_OK) != 0) {
    return Status::Error("worker executable " + worker_path_ + " not found or not executable");
  }
  // Everything the child needs is prepared before fork: only async-signal-safe calls after it.
  std::vector<std::string> args = {worker_path_, "serve", "--server", r.server_url, "--job", r.job_name,
                                   "--work", r.work_dir};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_strings;
  for (char** e = environ; *e; ++e) {
    if (std::strncmp(*e, "SOCNAV_TOKEN=", 13) != 0 && std::strncmp(*e, "SOCNAV_LEASE=", 13) != 0) {
      env_strings.emplace_back(*e);
    }
  }
  env_strings.push_back("SOCNAV_LEASE=" + r.lease);
  if (!r.token.empty()) env_strings.push_back("SOCNAV_TOKEN=" + r.token);
  std::vector<char*> envp;
  for (auto& e : env_strings) envp.push_back(e.data());
  envp.push_back(nullptr);
  const int log_fd = open(r.log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (log_fd < 0) return Status::Error("cannot open " + r.log_path + ": " + std::strerror(errno));
  const int null_fd = open("/dev/null", O_RDONLY | O_CLOEXEC);
  const pid_t parent = getpid();

  const pid_t pid = fork();
  if (pid < 0) {
    close(log_fd);
    if (null_fd >= 0) close(null_fd);
    return Status::Error(std::string("fork: ") + std::strerror(errno));
  }
  if (pid == 0) {
    setpgid(0, 0);
    // A worker whose daemon died (even by SIGKILL) is told to stop; the restarted daemon requeues its job.
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(127);
    if (null_fd >= 0) dup2(null_fd, 0);
    dup2(log_fd, 1);
    dup2(log_fd, 2);
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    signal(SIGPIPE, SIG_DFL);
    // Nothing else the daemon holds open reaches the worker (an upload being written, the database, the
    // request log, another worker's pipes), whether or not it was opened close-on-exec.
    close_range(3, ~0U, 0);
    execve(argv[0], argv.data(), envp.data());
    _exit(127);
  }
  setpgid(pid, pid);  // also in the parent, so the group exists before any Terminate
  close(log_fd);
  if (null_fd >= 0) close(null_fd);
  procs_[r.job_id] = Proc{pid, r.lease, false, {}};
  *pid_out = pid;
  return Status::Ok();
}

void LocalExecutor::Terminate(int64_t job_id, std::chrono::milliseconds grace) {
  auto it = procs_.find(job_id);
  if (it == procs_.end() || it->second.terminating) return;
  kill(-it->second.pid, SIGTERM);
  it->second.terminating = true;
  it->second.kill_at = std::chrono::steady_clock::now() + grace;
}

std::vector<ExitReport> LocalExecutor::Poll() {
  std::vector<ExitReport> out;
  const auto now = std::chrono::steady_clock::now();
  for (auto it = procs_.begin(); it != procs_.end();) {
    std::string how;
    bool clean = false;
    if (ReapIfDone(it->second.pid, &how, &clean)) {
      out.push_back({it->first, it->second.lease, how, clean});
      it = procs_.erase(it);
      continue;
    }
    if (it->second.terminating && now >= it->second.kill_at) kill(-it->second.pid, SIGKILL);
    ++it;
  }
  return out;
}

bool LocalExecutor::Runs(int64_t job_id, const std::string& lease) const {
  auto it = procs_.find(job_id);
  return it != procs_.end() && it->second.lease == lease;
}

void LocalExecutor::Shutdown(std::chrono::milliseconds grace) {
  if (procs_.empty()) return;
  for (auto& [id, p] : procs_) kill(-p.pid, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + grace;
  while (!procs_.empty() && std::chrono::steady_clock::now() < deadline) {
    Poll();
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  for (auto& [id, p] : procs_) kill(-p.pid, SIGKILL);
  for (auto& [id, p] : procs_) waitpid(p.pid, nullptr, 0);
  procs_.clear();
}

void KillOrphanWorker(int64_t pid, const std::string& job_name, std::chrono::milliseconds grace) {
  if (pid <= 1) return;
  auto is_ours = [&]() {
    std::ifstream f("/proc/" + std::to_string(pid) + "/cmdline", std::ios::binary);
    if (!f) return false;
    std::stringstream ss;
    ss << f.rdbuf();
    std::string cmd = ss.str();
    for (char& c : cmd) {
      if (c == '\0') c = ' ';
    }
    return cmd.find("socnav-worker") != std::string::npos && cmd.find(" " + job_name + " ") != std::string::npos;
  };
  auto alive = [&]() {
    std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
    std::string line;
    if (!std::getline(f, line)) return false;
    const size_t close_paren = line.rfind(')');
    return close_paren != std::string::npos && close_paren + 2 < line.size() && line[close_paren + 2] != 'Z';
  };
  if (!is_ours()) return;
  const pid_t pgid = getpgid(static_cast<pid_t>(pid));
  const pid_t target = pgid == static_cast<pid_t>(pid) ? -pgid : static_cast<pid_t>(pid);
  kill(target, SIGTERM);
  const auto deadline = std::chrono::steady_clock::now() + grace;
  while (alive() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (alive()) kill(target, SIGKILL);
}

}  // namespace socnav::server
