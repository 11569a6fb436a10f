// bench_server: socnavd under load with 1,000,000 stored metric points.
//
//   build/bench/bench_server [--json] [--points N] [--experiments N] [--requests N] [--wrk-seconds S]
//                            [--socnavd PATH]
//
// Fills a fresh data folder through the Store (an experiment of 4 training seeds x 7 series, N points in all,
// and 12 finished eval jobs, then more experiments of 4 jobs each up to --experiments, default 1,000), starts
// the real socnavd (or --socnavd PATH, e.g. an older build) on a free loopback port, then measures
//   - p50/p99 latency of GET /v1/experiments/{id}/curves?points=500, of GET /v1/experiments/{id}/results and
//     of the experiment list (GET /v1/experiments, 50 and 200 a page) (sequential requests over one
//     keep-alive connection; the first 3 of each are not counted),
//   - requests/s of GET /healthz and GET /v1/experiments/{id} under wrk (2 threads, 16 connections).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include <httplib.h>

#include "server/store.h"

using namespace socnav::server;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  close(fd);
  return ntohs(a.sin_port);
}

std::string Fill(Store& store, long total_points) {
  const std::vector<std::string> series = {"train/return", "train/success", "eval/success_rate", "eval/return",
                                           "loss/critic", "loss/actor", "alpha"};
  const std::vector<std::pair<std::string, int>> cells = {{"WALLS-G", 3}, {"WALLS-H", 6}, {"WALLS-I", 4}};
  Json spec = {{"name", "bench"},
               {"policies", {{{"name", "T1"}, {"train", {{"set", "T1"}, {"pedestrians", 6}, {"env_steps", 200000},
                                                          {"seeds", {1, 2, 3, 4}}}}}}},
               {"evaluate", {{"layouts", {{"WALLS-G", {3}}, {"WALLS-H", {6}}, {"WALLS-I", {4}}}}, {"runs", 3}, {"episodes", 100}}}};
  Expansion e;
  for (int seed = 1; seed <= 4; ++seed) {
    ExpandedJob j;
    j.kind = "train";
    j.policies = {"T1"};
    j.seed = seed;
    j.spec = {{"kind", "train"}, {"seed", seed}};
    e.jobs.push_back(j);
  }
  for (int seed = 1; seed <= 4; ++seed) {
    for (const auto& [layout, peds] : cells) {
      ExpandedJob j;
      j.kind = "eval";
      j.policies = {"T1"};
      j.seed = seed;
      j.layout = layout;
      j.pedestrians = peds;
      j.spec = {{"kind", "eval"}};
      e.jobs.push_back(j);
    }
  }
  const auto created = store.CreateExperiment(spec, e, "", "bench");
  const auto jobs = store.ExperimentJobs(created.id);
  const long per_series = total_points / (4 * static_cast<long>(series.size()));
  for (const auto& j : jobs) {
    const double now = Now();
    store.StartAttempt(j.id, "bench", now + 3600, now);
    if (j.kind == "train") {
      for (const auto& name : series) {
        for (long start = 0; start < per_series; start += 20000) {
          Json batch = Json::array();
          for (long k = start; k < std::min(per_series, start + 20000); ++k) {
            batch.push_back({{"series", name}, {"step", k * 10}, {"value", std::sin(k * 1e-3) + j.id * 0.01},
                             {"wall_time", k * 0.05}});
          }
          store.AddMetricsUnchecked(j.id, batch);
        }
      }
      store.Finish(j.id, "bench", "succeeded", nullptr, "", Now());
    } else {
      Json runs = Json::array();
      for (int r = 0; r < 3; ++r) {
        runs.push_back({{"run", r}, {"episodes", 100}, {"success", 90 + r}, {"pedestrian_collision", 5},
                        {"obstacle_collision", 3}, {"timeout", 2 - r}, {"pso_sum", 140.0}, {"pso_sumsq", 400.0},
                        {"path_length_sum", 1300.0}, {"time_to_goal_sum", 1700.0}});
      }
      Json result = {{"policy", "T1"}, {"rows", {{{"layout", *j.layout}, {"pedestrians", *j.pedestrians}, {"runs", runs}}}}};
      store.Finish(j.id, "bench", "succeeded", result, "", Now());
    }
  }
  return ExperimentName(created.id);
}

// Experiments of one train job and 3 eval jobs each (2 of them finished, as on a busy daemon), up to `total`.
void FillList(Store& store, long total) {
  for (long i = store.ExperimentCount(); i < total; ++i) {
    Json spec = {{"name", "list-" + std::to_string(i)},
                 {"policies", {{{"name", "P"}, {"train", {{"layouts", {"WALLS-A"}}, {"env_steps", 1000}, {"seeds", {1}}}}}}},
                 {"evaluate", {{"layouts", {{"WALLS-A", {1, 2, 3}}}}, {"runs", 1}, {"episodes", 10}}}};
    Expansion e;
    ExpandedJob t;
    t.kind = "train";
    t.policies = {"P"};
    t.seed = 1;
    t.spec = {{"kind", "train"}, {"seed", 1}, {"layouts", {"WALLS-A"}}, {"env_steps", 1000}};
    e.jobs.push_back(t);
    for (int peds = 1; peds <= 3; ++peds) {
      ExpandedJob j;
      j.kind = "eval";
      j.policies = {"P"};
      j.seed = 1;
      j.layout = "WALLS-A";
      j.pedestrians = peds;
      j.spec = {{"kind", "eval"}, {"layouts", {{"WALLS-A", {peds}}}}, {"runs", 1}, {"episodes", 10}};
      j.depends_on = {0};
      e.jobs.push_back(j);
    }
    const auto created = store.CreateExperiment(spec, e, "", "list");
    const auto jobs = store.ExperimentJobs(created.id);
    for (size_t k = 0; k < 2; ++k) {
      const double now = Now();
      store.StartAttempt(jobs[k].id, "bench", now + 3600, now);
      store.Finish(jobs[k].id, "bench", "succeeded", nullptr, "", Now());
    }
  }
}

struct Latency {
  double p50_ms, p99_ms, mean_ms;
  size_t bytes;
};

Latency Measure(const std::string& url, const std::string& path, int n, const httplib::Headers& h = {}) {
  httplib::Client c(url);
  c.set_keep_alive(true);
  c.set_tcp_nodelay(true);
  c.set_read_timeout(60);
  std::vector<double> ms;
  size_t bytes = 0;
  for (int i = 0; i < n + 3; ++i) {
    const auto t0 = Clock::now();
    auto r = c.Get(path, h);
    const double dt = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (!r || r->status != 200) {
      std::cerr << "bench_server: GET " << path << " failed\n";
      std::exit(1);
    }
    bytes = r->body.size();
    if (i >= 3) ms.push_back(dt);  // the first requests warm the page cache and the connection
  }
  std::sort(ms.begin(), ms.end());
  double sum = 0;
  for (double v : ms) sum += v;
  auto pct = [&](double p) { return ms[std::min(ms.size() - 1, static_cast<size_t>(p * ms.size()))]; };
  return {pct(0.50), pct(0.99), sum / ms.size(), bytes};
}

double Wrk(const std::string& url, int seconds) {
  const std::string cmd = "wrk -t2 -c16 -d" + std::to_string(seconds) + "s " + url + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return -1;
  char line[512];
  double rps = -1;
  while (std::fgets(line, sizeof line, p)) {
    if (std::sscanf(line, "Requests/sec: %lf", &rps) == 1) break;
  }
  pclose(p);
  return rps;
}

}  // namespace

int main(int argc, char** argv) {
  bool json = false;
  long points = 1'000'000, experiments = 1000;
  std::string socnavd = SOCNAVD_PATH;
  int requests = 200, wrk_seconds = 10;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--json") json = true;
    else if (a == "--points" && i + 1 < argc) points = std::stol(argv[++i]);
    else if (a == "--requests" && i + 1 < argc) requests = std::stoi(argv[++i]);
    else if (a == "--experiments" && i + 1 < argc) experiments = std::stol(argv[++i]);
    else if (a == "--socnavd" && i + 1 < argc) socnavd = argv[++i];
    else if (a == "--wrk-seconds" && i + 1 < argc) wrk_seconds = std::stoi(argv[++i]);
    else {
      std::cerr << "usage: bench_server [--json] [--points N] [--experiments N] [--requests N] [--wrk-seconds S] "
                   "[--socnavd PATH]\n";
      return 2;
    }
  }
  std::string dir = (fs::temp_directory_path() / "socnav-bench-XXXXXX").string();
  if (!mkdtemp(dir.data())) return 1;
  const auto t0 = Clock::now();
  std::string exp;
  {
    Store store(dir + "/data");
    exp = Fill(store, points);
    FillList(store, experiments);
  }
  const double fill_s = std::chrono::duration<double>(Clock::now() - t0).count();
  const int port = FreePort();
  const std::string url = "http://127.0.0.1:" + std::to_string(port);
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string listen = "127.0.0.1:" + std::to_string(port), data = dir + "/data";
    dup2(2, 1);  // the daemon's banner must not mix with the JSON on stdout
    execl(socnavd.c_str(), socnavd.c_str(), "--listen", listen.c_str(), "--data", data.c_str(), "--quiet", "--http-threads",
          "16", static_cast<char*>(nullptr));
    _exit(127);
  }
  bool up = false;
  for (int i = 0; i < 200 && !up; ++i) {
    httplib::Client c(url);
    auto r = c.Get("/healthz");
    up = r && r->status == 200;
    if (!up) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  Json out;
  if (up) {
    const Latency curves = Measure(url, "/v1/experiments/" + exp + "/curves?points=500", requests);
    const Latency results = Measure(url, "/v1/experiments/" + exp + "/results", requests);
    const Latency csv = Measure(url, "/v1/experiments/" + exp + "/results", requests / 2, {{"Accept", "text/csv"}});
    const Latency list50 = Measure(url, "/v1/experiments", requests);
    const Latency list200 = Measure(url, "/v1/experiments?limit=200", requests / 2);
    const double healthz_rps = Wrk(url + "/healthz", wrk_seconds);
    const double experiment_rps = Wrk(url + "/v1/experiments/" + exp, wrk_seconds);
    auto lat = [](const Latency& l) {
      return Json{{"p50_ms", l.p50_ms}, {"p99_ms", l.p99_ms}, {"mean_ms", l.mean_ms}, {"response_bytes", l.bytes}};
    };
    char host[256] = "";
    gethostname(host, sizeof host);
    double load[3] = {0, 0, 0};
    getloadavg(load, 3);
    out = {{"machine", {{"host", host}, {"cores", std::thread::hardware_concurrency()}, {"load_average_1m", load[0]}}},
           {"socnavd", socnavd},
           {"stored_metric_points", points},
           {"stored_experiments", experiments},
           {"fill_seconds", fill_s},
           {"results",
            {{{"request", "GET /v1/experiments/{id}/curves?points=500"}, {"series", 28}, {"latency", lat(curves)}},
             {{"request", "GET /v1/experiments/{id}/results"}, {"latency", lat(results)}},
             {{"request", "GET /v1/experiments/{id}/results (text/csv)"}, {"latency", lat(csv)}},
             {{"request", "GET /v1/experiments (50 of " + std::to_string(experiments) + ")"}, {"latency", lat(list50)}},
             {{"request", "GET /v1/experiments?limit=200"}, {"latency", lat(list200)}},
             {{"request", "GET /healthz"}, {"wrk", "-t2 -c16"}, {"requests_per_second", healthz_rps}},
             {{"request", "GET /v1/experiments/{id}"}, {"wrk", "-t2 -c16"}, {"requests_per_second", experiment_rps}}}}};
  }
  kill(pid, SIGTERM);
  waitpid(pid, nullptr, 0);
  std::error_code ec;
  fs::remove_all(dir, ec);
  if (!up) {
    std::cerr << "bench_server: socnavd did not start\n";
    return 1;
  }
  if (json) {
    std::cout << out.dump() << "\n";
  } else {
    std::cout << out.dump(2) << "\n";
  }
  return 0;
}
