#include "tests/daemon_harness.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

namespace socnav::test {

namespace fs = std::filesystem;

int FreeLoopbackPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr);
  socklen_t len = sizeof addr;
  getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  close(fd);
  return ntohs(addr.sin_port);
}

std::string MakeTempDir(const std::string& tag) {
  std::string pattern = (fs::temp_directory_path() / ("socnav-" + tag + "-XXXXXX")).string();
  if (!mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed");
  return pattern;
}

bool Alive(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string line;
  if (!std::getline(f, line)) return false;
  const size_t p = line.rfind(')');
  return p != std::string::npos && p + 2 < line.size() && line[p + 2] != 'Z';
}

std::vector<pid_t> FindProcesses(const std::vector<std::string>& needles) {
  std::vector<pid_t> out;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream f(entry.path() / "cmdline", std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    std::string cmd = ss.str();
    for (char& c : cmd) {
      if (c == '\0') c = ' ';
    }
    bool all = !cmd.empty();
    for (const auto& n : needles) all = all && cmd.find(n) != std::string::npos;
    const pid_t pid = static_cast<pid_t>(std::stol(name));
    if (all && pid != getpid() && Alive(pid)) out.push_back(pid);
  }
  return out;
}

bool WaitFor(const std::function<bool()>& done, std::chrono::milliseconds timeout, std::chrono::milliseconds period) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    if (done()) return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(period);
  }
}

std::string RepoRoot() {
  const char* r = std::getenv("SOCNAV_ROOT");
  return r ? r : SOCNAV_SOURCE_DIR;
}

Daemon::Daemon(std::vector<std::string> extra, std::string tag)
    : extra_(std::move(extra)), data_(MakeTempDir(tag)), port_(FreeLoopbackPort()) {}

Daemon::~Daemon() {
  if (pid_ > 0) Kill(SIGTERM);
  // Whatever still reports to this daemon's port is a leftover of a failed test.
  // (Local workers report to the daemon's worker listener; their --work folder is under this data folder.)
  for (pid_t p : FindProcesses({"socnav-worker", data_ + "/"})) kill(p, SIGKILL);
  for (pid_t p : FindProcesses({"socnav-worker", "127.0.0.1:" + std::to_string(port_)})) kill(p, SIGKILL);
  std::error_code ec;
  if (!std::getenv("SOCNAV_KEEP_TEST_DATA")) fs::remove_all(data_, ec);
}

void Daemon::Start() {
  // SOCNAV_TEST_SOCNAVD runs the tests against another build of the daemon (e.g. to see a regression test
  // fail on the code before its fix).
  const char* daemon = std::getenv("SOCNAV_TEST_SOCNAVD");
  std::vector<std::string> args = {daemon ? daemon : SOCNAVD_PATH, "--listen", "127.0.0.1:" + std::to_string(port_), "--data",
                                   data_ + "/data", "--worker", WORKER_PATH, "--quiet"};
  args.insert(args.end(), extra_.begin(), extra_.end());
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string log = data_ + "/daemon.log";
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    execv(argv[0], argv.data());
    _exit(127);
  }
  pid_ = pid;
  const bool up = WaitFor([&] {
    httplib::Client c(url());
    c.set_connection_timeout(1);
    auto r = c.Get("/healthz");
    // 503: up, but its executor cannot start workers yet (the Slurm controller does not answer).
    return r && (r->status == 200 || r->status == 503);
  }, std::chrono::seconds(30), std::chrono::milliseconds(100));
  if (!up) throw std::runtime_error("socnavd did not come up: " + LogTail());
}

void Daemon::Kill(int signal) {
  if (pid_ <= 0) return;
  kill(pid_, signal);
  int status = 0;
  const bool gone = WaitFor([&] { return waitpid(pid_, &status, WNOHANG) == pid_; }, std::chrono::seconds(30),
                            std::chrono::milliseconds(50));
  if (!gone) {
    kill(pid_, SIGKILL);
    waitpid(pid_, &status, 0);
  }
  pid_ = -1;
}

void Daemon::Restart() { Start(); }

std::string Daemon::LogTail() const {
  std::ifstream f(data_ + "/daemon.log");
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string s = ss.str();
  return s.size() > 4000 ? s.substr(s.size() - 4000) : s;
}

httplib::Result Daemon::Get(const std::string& path, const httplib::Headers& headers) {
  httplib::Client c(url());
  c.set_read_timeout(60);
  return c.Get(path, headers);
}

httplib::Result Daemon::Post(const std::string& path, const std::string& body, const httplib::Headers& headers) {
  httplib::Client c(url());
  c.set_read_timeout(60);
  return c.Post(path, headers, body, "application/json");
}

httplib::Result Daemon::Delete(const std::string& path, const httplib::Headers& headers) {
  httplib::Client c(url());
  return c.Delete(path, headers);
}

Json Daemon::GetJson(const std::string& path) {
  auto r = Get(path);
  if (!r) throw std::runtime_error("GET " + path + ": no answer");
  if (r->status != 200) throw std::runtime_error("GET " + path + ": " + std::to_string(r->status) + " " + r->body);
  return Json::parse(r->body);
}

Json Daemon::WaitExperiment(const std::string& id, const std::vector<std::string>& states, std::chrono::seconds timeout) {
  Json last;
  WaitFor([&] {
    auto r = Get("/v1/experiments/" + id);
    if (!r || r->status != 200) return false;
    last = Json::parse(r->body);
    for (const auto& s : states) {
      if (last["status"] == s) return true;
    }
    return false;
  }, timeout, std::chrono::milliseconds(250));
  return last;
}

std::string ReadFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

Json TinyExperiment(const std::string& name, long env_steps, bool eval, long checkpoint_every) {
  Json spec = {
      {"name", name},
      {"policies",
       {{{"name", "tiny"},
         {"train",
          {{"layouts", {"WALLS-A"}},
           {"pedestrians", {0, 2}},
           {"env_steps", env_steps},
           {"seeds", {1}},
           {"num_envs", 2},
           {"eval_every", 0},
           {"eval_episodes", 0},
           {"checkpoint_every", checkpoint_every},
           {"log_every", 50},
           {"sac", {{"batch_size", 16}, {"hidden", 16}, {"warmup_steps", 100}, {"buffer_size", 2000}}}}}}}}};
  if (eval) spec["evaluate"] = {{"layouts", {{"WALLS-A", {1}}}}, {"runs", 1}, {"episodes", 3}, {"record", 1}};
  return spec;
}

Json PacedExperiment(const std::string& name, long env_steps, bool eval, long checkpoint_every) {
  Json spec = TinyExperiment(name, env_steps, eval, checkpoint_every);
  Json& sac = spec["policies"][0]["train"]["sac"];
  sac["batch_size"] = 256;
  sac["hidden"] = 256;
  return spec;
}

}  // namespace socnav::test
