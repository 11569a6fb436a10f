// Test harness: a real socnavd on a free loopback port with its own data folder, and helpers to drive it.
//
// Every wait is bounded; the destructor stops the daemon (SIGTERM, then SIGKILL) and kills any worker process
// still reporting to its port, so a failing test leaves nothing running.
#pragma once

#include <signal.h>
#include <sys/types.h>

#include <chrono>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <httplib.h>
#include <nlohmann/json.hpp>

namespace socnav::test {

using Json = nlohmann::json;

int FreeLoopbackPort();
std::string MakeTempDir(const std::string& tag);
// Pids of live (non-zombie) processes whose command line contains every one of `needles`.
std::vector<pid_t> FindProcesses(const std::vector<std::string>& needles);
bool Alive(pid_t pid);
// Polls `done` every `period` until it is true or `timeout` passed; returns its last value.
bool WaitFor(const std::function<bool()>& done, std::chrono::milliseconds timeout,
             std::chrono::milliseconds period = std::chrono::milliseconds(200));

class Daemon {
 public:
  // `extra`: more socnavd flags (e.g. {"--token", "t"}). The data folder is kept across Restart().
  explicit Daemon(std::vector<std::string> extra = {}, std::string tag = "daemon");
  ~Daemon();

  void Start();
  void Kill(int signal);  // sends it and reaps the daemon
  void Restart();         // Start() again on the same port and data
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  int port() const { return port_; }
  const std::string& data_dir() const { return data_; }
  pid_t pid() const { return pid_; }
  std::string LogTail() const;

  // Requests; `token` adds the bearer header.
  httplib::Result Get(const std::string& path, const httplib::Headers& headers = {});
  httplib::Result Post(const std::string& path, const std::string& body, const httplib::Headers& headers = {});
  httplib::Result Delete(const std::string& path, const httplib::Headers& headers = {});
  Json GetJson(const std::string& path);

  // Waits for the experiment to reach one of `states`; returns its last JSON.
  Json WaitExperiment(const std::string& id, const std::vector<std::string>& states, std::chrono::seconds timeout);

 private:
  std::vector<std::string> extra_;
  std::string data_;
  int port_ = 0;
  pid_t pid_ = -1;
};

// A whole file's bytes ("" when it cannot be read): /proc entries, logs, stored artifacts.
std::string ReadFile(const std::string& path);

// The repository root (SOCNAV_ROOT) and the tiny real experiments the tests run.
std::string RepoRoot();
// A train job of `env_steps` on WALLS-A with 0-2 pedestrians and a tiny network, and (if eval) an eval of
// 1 run x 3 episodes (1 recorded) on WALLS-A with 1 pedestrian.
Json TinyExperiment(const std::string& name, long env_steps, bool eval, long checkpoint_every = 100);
// TinyExperiment with a network of 2 x 256 and batches of 256: each update takes milliseconds, so a job of a
// few thousand steps stays running for many seconds after its first checkpoint, long enough for a test to
// act on it (kill its worker, kill the daemon) whatever the speed of the machine's SAC update.
Json PacedExperiment(const std::string& name, long env_steps, bool eval, long checkpoint_every);

}  // namespace socnav::test
