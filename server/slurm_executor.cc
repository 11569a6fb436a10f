#include "server/slurm_executor.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <set>
#include <sstream>

namespace socnav::server {

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

// The executable for `tool`: in bin_dir, or the first in PATH. "" when there is none.
std::string FindTool(const std::string& bin_dir, const std::string& tool) {
  if (!bin_dir.empty()) {
    const std::string p = bin_dir + "/" + tool;
    return access(p.c_str(), X_OK) == 0 ? p : "";
  }
  const char* path = std::getenv("PATH");
  std::stringstream ss(path ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(ss, dir, ':')) {
    if (dir.empty()) continue;
    const std::string p = dir + "/" + tool;
    if (access(p.c_str(), X_OK) == 0) return p;
  }
  return "";
}

// Single-quoted for /bin/sh.
std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "'\\''";
    else out += c;
  }
  return out + "'";
}

std::string Trim(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  size_t i = 0;
  while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  return s.substr(i);
}

std::string FirstLines(const std::string& s, size_t max_chars = 600) {
  std::string t = Trim(s);
  if (t.size() > max_chars) t = t.substr(0, max_chars) + "...";
  return t;
}

}  // namespace

SlurmExecutor::SlurmExecutor(SlurmOptions options, std::string daemon_worker_path, int capacity)
    : options_(std::move(options)),
      worker_path_(options_.worker_path.empty() ? std::move(daemon_worker_path) : options_.worker_path),
      capacity_(capacity < 1 ? 1 : capacity) {}

ToolRun SlurmExecutor::RunTool(const std::string& tool, const std::vector<std::string>& args,
                               const std::vector<std::string>& env, const std::string& input) const {
  ToolRun r;
  const std::string exe = FindTool(options_.bin_dir, tool);
  if (exe.empty()) {
    r.problem = tool + " not found " + (options_.bin_dir.empty() ? "in PATH" : "in " + options_.bin_dir) +
                " (the Slurm client commands are needed for --executor slurm)";
    return r;
  }
  // Everything the child needs is built before fork: only async-signal-safe calls after it.
  std::vector<std::string> argv_s = {exe};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::set<std::string> replaced;
  for (const auto& e : env) replaced.insert(e.substr(0, e.find('=') + 1));
  std::vector<std::string> env_s;
  for (char** e = environ; *e; ++e) {
    const std::string kv = *e;
    const std::string key = kv.substr(0, kv.find('=') + 1);
    // A daemon started inside a Slurm allocation must not hand that allocation's settings to its jobs.
    const bool slurm_job_var = key.rfind("SLURM_", 0) == 0 && key != "SLURM_CONF=";
    if (replaced.count(key) || slurm_job_var || key == "SOCNAV_LEASE=" || key == "SOCNAV_TOKEN=") continue;
    env_s.push_back(kv);
  }
  env_s.insert(env_s.end(), env.begin(), env.end());
  std::vector<char*> envp;
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);

  int in_pipe[2], out_pipe[2], err_pipe[2];
  if (pipe2(in_pipe, O_CLOEXEC) != 0) {
    r.problem = std::string("pipe: ") + std::strerror(errno);
    return r;
  }
  if (pipe2(out_pipe, O_CLOEXEC) != 0 || pipe2(err_pipe, O_CLOEXEC) != 0) {
    r.problem = std::string("pipe: ") + std::strerror(errno);
    close(in_pipe[0]);
    close(in_pipe[1]);
    return r;
  }
  const pid_t pid = fork();
  if (pid < 0) {
    r.problem = std::string("fork: ") + std::strerror(errno);
    for (int fd : {in_pipe[0], in_pipe[1], out_pipe[0], out_pipe[1], err_pipe[0], err_pipe[1]}) close(fd);
    return r;
  }
  if (pid == 0) {
    setpgid(0, 0);
    dup2(in_pipe[0], 0);
    dup2(out_pipe[1], 1);
    dup2(err_pipe[1], 2);
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    signal(SIGPIPE, SIG_DFL);
    close_range(3, ~0U, 0);  // only the three pipes reach the command (local_executor.cc says why)
    execve(argv[0], argv.data(), envp.data());
    _exit(127);
  }
  close(in_pipe[0]);
  close(out_pipe[1]);
  close(err_pipe[1]);
  fcntl(in_pipe[1], F_SETFL, O_NONBLOCK);
  size_t written = 0;
  int in_fd = in_pipe[1];
  if (input.empty()) {
    close(in_fd);
    in_fd = -1;
  }
  const auto deadline = Clock::now() + std::chrono::milliseconds(static_cast<int64_t>(options_.command_timeout_s * 1000));
  bool timed_out = false;
  int open_fds = 2;
  int out_fd = out_pipe[0], err_fd = err_pipe[0];
  while (open_fds > 0 || in_fd >= 0) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      break;
    }
    pollfd fds[3];
    int n = 0;
    if (out_fd >= 0) fds[n++] = {out_fd, POLLIN, 0};
    if (err_fd >= 0) fds[n++] = {err_fd, POLLIN, 0};
    if (in_fd >= 0) fds[n++] = {in_fd, POLLOUT, 0};
    if (poll(fds, n, static_cast<int>(std::min<int64_t>(left, 1000))) < 0 && errno != EINTR) break;
    for (int i = 0; i < n; ++i) {
      if (!fds[i].revents) continue;
      if (fds[i].fd == in_fd) {
        const ssize_t w = write(in_fd, input.data() + written, input.size() - written);
        if (w > 0) written += static_cast<size_t>(w);
        if (w < 0 && errno != EAGAIN && errno != EINTR) written = input.size();
        if (written >= input.size()) {
          close(in_fd);
          in_fd = -1;
        }
        continue;
      }
      char buf[4096];
      const ssize_t got = read(fds[i].fd, buf, sizeof buf);
      if (got > 0) {
        (fds[i].fd == out_fd ? r.out : r.err).append(buf, static_cast<size_t>(got));
      } else if (got == 0 || (errno != EAGAIN && errno != EINTR)) {
        close(fds[i].fd);
        (fds[i].fd == out_fd ? out_fd : err_fd) = -1;
        --open_fds;
      }
    }
  }
  for (int fd : {in_fd, out_fd, err_fd}) {
    if (fd >= 0) close(fd);
  }
  if (timed_out) kill(-pid, SIGKILL);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out) {
    r.problem = tool + " did not answer within " + std::to_string(static_cast<int>(options_.command_timeout_s)) + " s";
  } else if (WIFEXITED(status)) {
    r.exit_code = WEXITSTATUS(status);
    if (r.exit_code == 127 && r.out.empty() && r.err.empty()) r.problem = "cannot execute " + exe;
  } else {
    r.problem = tool + " killed by signal " + std::to_string(WTERMSIG(status));
  }
  return r;
}

void SlurmExecutor::SetHealth(const std::string& problem) {
  std::lock_guard lock(health_mutex_);
  health_ = problem;
}

std::string SlurmExecutor::Health() const {
  std::lock_guard lock(health_mutex_);
  return health_;
}

int SlurmExecutor::Capacity() const { return Health().empty() ? capacity_ : 0; }

Status SlurmExecutor::Check() {
  for (const char* tool : {"sbatch", "squeue", "scancel", "sinfo"}) {
    if (FindTool(options_.bin_dir, tool).empty()) {
      return Status::Error(std::string(tool) + " not found " +
                           (options_.bin_dir.empty() ? "in PATH" : "in " + options_.bin_dir) +
                           " (install the Slurm client commands, or set slurm.bin_dir)");
    }
  }
  // sinfo lists the partitions the controller knows; its failure means the controller did not answer.
  const ToolRun r = RunTool("sinfo", {"--noheader", "--format=%R"});
  if (!r.problem.empty() || r.exit_code != 0) {
    SetHealth("Slurm controller not reachable: " + (r.problem.empty() ? FirstLines(r.err + r.out) : r.problem));
    next_poll_ = Clock::now() + std::chrono::milliseconds(static_cast<int64_t>(options_.poll_interval_s * 1000));
    return Status::Ok();
  }
  if (!options_.partition.empty()) {
    std::stringstream ss(r.out);
    std::string line;
    bool found = false;
    std::string known;
    while (std::getline(ss, line)) {
      line = Trim(line);
      if (line.empty()) continue;
      found |= line == options_.partition;
      known += (known.empty() ? "" : ", ") + line;
    }
    if (!found) {
      const std::string msg = "slurm partition \"" + options_.partition + "\" does not exist (the cluster has: " +
                              (known.empty() ? "none" : known) + ")";
      SetHealth(msg);
      return Status::Error(msg);
    }
  }
  SetHealth("");
  return Status::Ok();
}

Status SlurmExecutor::Launch(const LaunchRequest& r, int64_t* pid_out) {
  *pid_out = 0;  // no local process
  const std::string work = options_.work_dir.empty() ? r.work_dir : options_.work_dir + "/" + r.job_name;
  const std::string log = options_.log_dir.empty() ? r.log_path : options_.log_dir + "/" + r.job_name + ".log";
  std::vector<std::string> args = {"--parsable", "--no-requeue", "--job-name=" + SlurmJobName(r.job_name),
                                   "--ntasks=1", "--cpus-per-task=" + std::to_string(options_.cpus_per_job),
                                   "--output=" + log, "--open-mode=append", "--chdir=/tmp"};
  if (!options_.partition.empty()) args.push_back("--partition=" + options_.partition);
  if (!options_.account.empty()) args.push_back("--account=" + options_.account);
  if (!options_.qos.empty()) args.push_back("--qos=" + options_.qos);
  const std::string& time = r.kind == "train" ? options_.time_train : options_.time_eval;
  if (!time.empty()) args.push_back("--time=" + time);
  args.insert(args.end(), options_.sbatch_args.begin(), options_.sbatch_args.end());
  // The script holds no secret (scontrol shows it); the lease, which carries the attempt's secret, is in the
  // job's environment, which sbatch exports to the job (its default --export=ALL). The scheduler passes no
  // user token (LaunchRequest::token is empty), so none reaches a compute node.
  const std::string script = "#!/bin/sh\n# socnav " + r.job_name + " (" + r.kind + ")\n" +
                             "mkdir -p " + ShellQuote(work) + " 2>/dev/null\n" + "exec " + ShellQuote(worker_path_) +
                             " serve --server " + ShellQuote(r.server_url) + " --job " + r.job_name + " --work " +
                             ShellQuote(work) + "\n";
  std::vector<std::string> env = {"SOCNAV_LEASE=" + r.lease};
  if (!r.token.empty()) env.push_back("SOCNAV_TOKEN=" + r.token);
  const ToolRun run = RunTool("sbatch", args, env, script);
  if (!run.problem.empty()) return Status::Error("sbatch: " + run.problem);
  if (run.exit_code != 0) {
    return Status::Error("sbatch failed (exit code " + std::to_string(run.exit_code) + "): " + FirstLines(run.err + run.out));
  }
  std::string id = Trim(run.out);
  id = id.substr(0, id.find(';'));  // "123;cluster" on federated clusters
  if (id.empty() || id.find_first_not_of("0123456789_") != std::string::npos) {
    return Status::Error("sbatch answered no job id: " + FirstLines(run.out + run.err));
  }
  Tracked t;
  t.job_id = r.job_id;
  t.order = ++launches_;
  t.lease = r.lease;
  t.slurm_id = id;
  t.job_name = r.job_name;
  t.state = "PENDING";
  t.reason = "submitted";
  jobs_[id] = t;
  Changed(t);
  // Look again soon: a free node starts the job within a second or two.
  next_poll_ = std::min(next_poll_, Clock::now() + std::chrono::milliseconds(500));
  return Status::Ok();
}

SlurmExecutor::Tracked* SlurmExecutor::Newest(int64_t job_id) {
  Tracked* best = nullptr;
  for (auto& [id, t] : jobs_) {
    if (t.job_id == job_id && (!best || t.order > best->order)) best = &t;
  }
  return best;
}

const SlurmExecutor::Tracked* SlurmExecutor::Newest(int64_t job_id) const {
  return const_cast<SlurmExecutor*>(this)->Newest(job_id);
}

void SlurmExecutor::Terminate(int64_t job_id, std::chrono::milliseconds grace) {
  Tracked* found = Newest(job_id);
  if (!found || found->terminating) return;
  Tracked& t = *found;
  t.terminating = true;
  const auto now = Clock::now();
  if (t.state == "PENDING") {
    // Not started: nothing to checkpoint.
    RunTool("scancel", {t.slurm_id});
    t.killed = true;
    t.kill_at = now;
  } else {
    // SIGTERM to the batch step only: that is the worker (the script execs it); it checkpoints and reports.
    RunTool("scancel", {"--batch", "--signal=TERM", t.slurm_id});
    t.kill_at = now + grace;
  }
  t.give_up_at = t.kill_at + std::chrono::seconds(10);
  next_poll_ = std::min(next_poll_, now + std::chrono::milliseconds(500));
}

bool SlurmExecutor::Final(const std::string& state) {
  static const std::set<std::string> kLive = {"PENDING",   "RUNNING",      "CONFIGURING", "COMPLETING",
                                              "SUSPENDED", "REQUEUED",     "RESIZING",    "SIGNALING",
                                              "STAGE_OUT", "REQUEUE_HOLD", "REQUEUE_FED", "RESV_DEL_HOLD",
                                              "STOPPED"};
  return !kLive.count(state);
}

void SlurmExecutor::Changed(const Tracked& t) {
  updates_.push_back({t.job_id, t.slurm_id, t.state, t.reason, t.node});
}

bool SlurmExecutor::Refresh() {
  std::string ids;
  for (const auto& [id, t] : jobs_) ids += (ids.empty() ? "" : ",") + id;
  const ToolRun r = RunTool("squeue", {"--noheader", "--states=all", "--jobs=" + ids, "--format=%i|%j|%T|%r|%N"});
  // squeue fails with "Invalid job id specified" when none of the ids is known any more (purged after
  // MinJobAge): an answer, not an outage.
  const bool none_known = r.problem.empty() && r.exit_code != 0 && r.err.find("Invalid job id") != std::string::npos;
  if (!r.problem.empty() || (r.exit_code != 0 && !none_known)) {
    SetHealth("Slurm controller not reachable: " + (r.problem.empty() ? FirstLines(r.err + r.out) : r.problem));
    return false;
  }
  std::map<std::string, std::vector<std::string>> rows;  // by Slurm id
  std::stringstream ss(r.out);
  std::string line;
  while (std::getline(ss, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    std::string field;
    while (std::getline(ls, field, '|')) f.push_back(Trim(field));
    if (f.size() >= 4) {
      f.resize(5);
      rows[f[0]] = f;
    }
  }
  for (auto& [id, t] : jobs_) {
    auto row = rows.find(id);
    if (row == rows.end()) {
      ++t.missing;
      continue;
    }
    t.missing = 0;
    const auto& f = row->second;
    std::string reason = f[3] == "None" ? "" : f[3];
    std::string node = f[4];
    if (f[2] != t.state || reason != t.reason || (!node.empty() && node != t.node)) {
      t.state = f[2];
      t.reason = reason;
      if (!node.empty()) t.node = node;
      Changed(t);
    }
  }
  return true;
}

std::vector<ExitReport> SlurmExecutor::Poll() {
  std::vector<ExitReport> out;
  const auto now = Clock::now();
  // Kill deadlines are due whatever the poll interval.
  for (auto& [id, t] : jobs_) {
    if (t.terminating && !t.killed && now >= t.kill_at) {
      RunTool("scancel", {"--full", "--signal=KILL", t.slurm_id});
      RunTool("scancel", {t.slurm_id});
      t.killed = true;
    }
  }
  if (now < next_poll_) return out;
  next_poll_ = now + std::chrono::milliseconds(static_cast<int64_t>(options_.poll_interval_s * 1000));
  if (jobs_.empty()) {
    // Nothing to look at; while unhealthy, see whether the controller is back.
    if (!Health().empty()) Check();
    return out;
  }
  if (!Refresh()) return out;
  if (Health().rfind("Slurm controller", 0) == 0) SetHealth("");
  for (auto it = jobs_.begin(); it != jobs_.end();) {
    Tracked& t = it->second;
    std::string how;
    bool clean = false;
    if (Final(t.state)) {
      how = "Slurm job " + t.slurm_id + " " + t.state + (t.reason.empty() ? "" : " (" + t.reason + ")") +
            (t.node.empty() ? "" : " on " + t.node);
      clean = t.state == "COMPLETED";
    } else if (t.missing >= 2) {
      how = "Slurm job " + t.slurm_id + " no longer known to Slurm";
      t.state = "UNKNOWN";
      Changed(t);
    } else if (t.terminating && now >= t.give_up_at) {
      // scancel did not end it: its node is gone. Slurm will end it when it declares the node down.
      how = "Slurm job " + t.slurm_id + " did not end after scancel (" + t.state +
            (t.node.empty() ? "" : " on " + t.node) + "); given up";
    } else {
      ++it;
      continue;
    }
    out.push_back({t.job_id, t.lease, how, clean});
    it = jobs_.erase(it);
  }
  return out;
}

bool SlurmExecutor::Runs(int64_t job_id, const std::string& lease) const {
  for (const auto& [id, t] : jobs_) {
    if (t.job_id == job_id && t.lease == lease) return true;
  }
  return false;
}

std::string SlurmExecutor::WaitingFor(int64_t job_id) const {
  const Tracked* newest = Newest(job_id);
  if (!newest || newest->terminating) return "";
  const Tracked& t = *newest;
  if (t.state != "PENDING" && t.state != "CONFIGURING" && t.state != "REQUEUED" && t.state != "SUSPENDED") return "";
  return "queued on Slurm as job " + t.slurm_id + (t.reason.empty() ? "" : " (" + t.reason + ")");
}

void SlurmExecutor::Shutdown(std::chrono::milliseconds) {
  // Jobs keep running on the cluster; a worker whose daemon stays away longer than the lease timeout gives
  // up by itself. Jobs being stopped are stopped now, so that a cancel is never lost.
  for (auto& [id, t] : jobs_) {
    if (t.terminating && !t.killed) RunTool("scancel", {id});
  }
  jobs_.clear();
}

std::vector<EngineJob> SlurmExecutor::EngineUpdates() {
  std::vector<EngineJob> out;
  out.swap(updates_);
  return out;
}

bool SlurmExecutor::Adopt(int64_t job_id, const std::string& job_name, const std::string& lease,
                          const std::string& engine_id) {
  if (engine_id.empty() || engine_id.find_first_not_of("0123456789_") != std::string::npos) return false;
  Tracked t;
  t.job_id = job_id;
  t.order = ++launches_;
  t.lease = lease;
  t.slurm_id = engine_id;
  t.job_name = job_name;
  const ToolRun r = RunTool("squeue", {"--noheader", "--states=all", "--jobs=" + engine_id, "--format=%i|%j|%T|%r|%N"});
  if (r.problem.empty() && r.exit_code == 0) {
    std::stringstream ss(r.out);
    std::string line;
    bool found = false;
    while (std::getline(ss, line)) {
      std::vector<std::string> f;
      std::stringstream ls(line);
      std::string field;
      while (std::getline(ls, field, '|')) f.push_back(Trim(field));
      f.resize(5);
      if (f[0] != engine_id) continue;
      // Only a job of ours for this very job: ids of a purged job may be reused by the cluster.
      if (f[1] != SlurmJobName(job_name) || Final(f[2])) return false;
      t.state = f[2];
      t.reason = f[3] == "None" ? "" : f[3];
      t.node = f[4];
      found = true;
    }
    if (!found) return false;
  } else if (r.problem.empty() && r.err.find("Invalid job id") != std::string::npos) {
    return false;
  }
  // Unreachable controller: keep it; the next successful poll decides.
  jobs_[engine_id] = t;
  Changed(t);
  return true;
}

}  // namespace socnav::server
