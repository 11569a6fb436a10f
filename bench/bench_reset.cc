// bench_reset: NavEnv resets per second with each RRT-Connect implementation, side by side in one run.
//
//   build/bench/bench_reset [--json] [--resets N] [--layout NAME] [--path own|reference]
//
// A reset samples the robot's start and goal, plans its path (RRT-Connect at the preferred clearance, then
// the tight one where that fails), places the pedestrians and takes the first observation. Each workload
// resets the same episodes (root seed 1) through the two plan::RrtPath implementations (own, reference),
// alternating in rounds of 200 so that load changes hit both, and checks that the two give the same first
// observation of every episode (it exits 1 at the first that differs). Reported: ms a reset for each, and the
// ratio own / reference. `--path` runs one implementation alone (for profiling; no ratio, no check).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/bench_common.h"
#include "core/base/rng.h"
#include "core/plan/planner.h"

int main(int argc, char** argv) {
  using namespace socnav;
  bool json = false;
  long resets = 4000;
  std::string only, alone;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) {
      json = true;
    } else if (!std::strcmp(argv[i], "--resets") && i + 1 < argc) {
      resets = std::atol(argv[++i]);
    } else if (!std::strcmp(argv[i], "--layout") && i + 1 < argc) {
      only = argv[++i];
    } else if (!std::strcmp(argv[i], "--path") && i + 1 < argc) {
      alone = argv[++i];
    } else {
      std::fprintf(stderr, "usage: bench_reset [--json] [--resets N] [--layout NAME] [--path own|reference]\n");
      return 2;
    }
  }
  if (resets <= 0) {
    std::fprintf(stderr, "bench_reset: --resets must be positive\n");
    return 2;
  }
  struct Workload { const char* layout; int pedestrians; };
  const Workload workloads[] = {{"WALLS-A", 2}, {"WALLS-H", 6}, {"WALLS-I", 4}, {"REAL-HOME", 6},
                                {"REAL-MARKET", 6}, {"PROC-1", 3}, {"FLAT-1", 3}};
  const plan::RrtPath paths[2] = {plan::RrtPath::kOwn, plan::RrtPath::kReference};
  int first = 0, last = 1;  // the implementations run
  if (!alone.empty()) {
    for (int k = 0; k < 2; ++k) {
      if (alone == plan::RrtPathName(paths[k])) first = last = k;
    }
    if (first != last) {
      std::fprintf(stderr, "bench_reset: --path must be own or reference (got \"%s\")\n", alone.c_str());
      return 2;
    }
  }
  nlohmann::json results = nlohmann::json::array();
  if (!bench::KnownWorkloadLayout(argv[0], only, workloads)) return 2;
  for (const Workload& w : workloads) {
    if (!only.empty() && only != w.layout) continue;
    env::EnvConfig config;
    const auto scene = bench::LoadScene(w.layout, config);
    if (!scene) return 1;
    struct Run {
      std::unique_ptr<env::NavEnv> env;
      Rng rng{1};
      double seconds = 0.0;
    };
    Run runs[2];
    for (int k = 0; k < 2; ++k) {
      runs[k].env = std::make_unique<env::NavEnv>(scene, config);
      runs[k].env->SetResetPlanner(paths[k]);
    }
    const long round = 200;
    for (long done = 0; done < resets; done += round) {
      const long n = std::min(round, resets - done);
      std::vector<std::vector<float>> obs(n, std::vector<float>(env::kObsDim));
      for (int k = first; k <= last; ++k) {
        Run& r = runs[k];
        const auto start = std::chrono::steady_clock::now();
        for (long i = 0; i < n; ++i) {
          if (Status s = r.env->Reset(r.rng.Next(), w.pedestrians); !s.ok()) {
            std::fprintf(stderr, "%s\n", s.message().c_str());
            return 1;
          }
          const float* o = r.env->Observation();
          if (k == first) {
            std::copy(o, o + env::kObsDim, obs[i].begin());
          } else if (!std::equal(o, o + env::kObsDim, obs[i].begin())) {
            std::fprintf(stderr, "bench_reset: %s episode %ld: the %s path's first observation differs from own's\n",
                         w.layout, done + i, plan::RrtPathName(paths[k]));
            return 1;
          }
        }
        r.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      }
    }
    nlohmann::json row = {{"layout", w.layout}, {"pedestrians", w.pedestrians}, {"resets", resets}};
    double ms[2] = {0, 0};
    for (int k = first; k <= last; ++k) {
      ms[k] = 1e3 * runs[k].seconds / resets;
      row[std::string("ms_per_reset_") + plan::RrtPathName(paths[k])] = ms[k];
    }
    if (first != last) row["own_over_reference"] = ms[0] / ms[1];
    results.push_back(row);
    if (!json && first == last) {
      std::printf("%-12s %2d peds: ms/reset %s %.3f\n", w.layout, w.pedestrians, plan::RrtPathName(paths[first]),
                  ms[first]);
    } else if (!json) {
      std::printf("%-12s %2d peds: ms/reset own %.3f  reference %.3f   own/reference %.3f\n", w.layout,
                  w.pedestrians, ms[0], ms[1], ms[0] / ms[1]);
    }
  }
  if (json) bench::PrintJson("bench_reset", results);
  return 0;
}
