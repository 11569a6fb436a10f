// bench_sim: environment steps per second on one core, with the cost split into the step's phases.
//
//   build/bench/bench_sim [--json] [--steps N] [--layout NAME] [--search scan|index|both]
//
// Random actions (seeded), auto-reset at episode end (resets are counted in the wall-clock but not in the
// phase split). Workloads: WALLS-A, WALLS-H and WALLS-I with 6 and 16 pedestrians, the two real buildings
// with 6. Each workload runs twice, the same episodes, alternating in rounds so that load changes hit both:
// the reference path ("scan": ORCA obstacle edges found by a scan of every edge, every pedestrian carrot
// walked down its field, NavEnv's reset through OMPL's stock set-up) and today's ("index": OrcaObstacles'
// grid index with the per-cell edge lists of the scene's obstacle range, the router's carrot walks worked
// out when the scene is built, the reset's faster planner, which skips RRT-Connect where start and goal are
// apart on the clearance grid). The two produce the same trajectories (orca_index_test, router_memo_test,
// plan_test), so only the time differs. Each workload also reports its scene build (`ms_scene_build`: the
// layout's load, obstacles, pedestrian fields and walks, planners), which no step or reset pays.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/bench_common.h"
#include "core/base/rng.h"
#include "core/env/nav_env.h"
#include "core/env/scene.h"
#include "core/layout/layout.h"

int main(int argc, char** argv) {
  using namespace socnav;
  bool json = false;
  long steps = 200000;
  std::string only;  // --layout NAME: that layout's workloads only
  std::string search = "both";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) json = true;
    else if (!std::strcmp(argv[i], "--steps") && i + 1 < argc) steps = std::atol(argv[++i]);
    else if (!std::strcmp(argv[i], "--layout") && i + 1 < argc) only = argv[++i];
    else if (!std::strcmp(argv[i], "--search") && i + 1 < argc) search = argv[++i];
    else {
      std::fprintf(stderr, "usage: bench_sim [--json] [--steps N] [--layout NAME] [--search scan|index|both]\n");
      return 2;
    }
  }
  struct Workload { const char* layout; int pedestrians; };
  const Workload workloads[] = {{"WALLS-A", 6}, {"WALLS-A", 16}, {"WALLS-H", 6}, {"WALLS-H", 16},
                                {"WALLS-I", 6}, {"WALLS-I", 16}, {"REAL-HOME", 6}, {"REAL-MARKET", 6}};
  nlohmann::json results = nlohmann::json::array();
  std::set<std::pair<std::string, int>> done;
  if (!bench::KnownWorkloadLayout(argv[0], only, workloads)) return 2;
  for (const Workload& w : workloads) {
    if (!only.empty() && only != w.layout) continue;
    env::EnvConfig config;
    const auto build_start = std::chrono::steady_clock::now();
    const auto scene = bench::LoadScene(w.layout, config);
    if (!scene) return 1;
    // The layout's load and scene build (obstacles and their index, the pedestrians' fields and walks, the
    // planners): once per layout in a worker, not part of any step or reset.
    const double scene_ms =
        1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - build_start).count();
    // A layout that allows fewer runs at its maximum, once (WALLS-A allows 4, WALLS-H 12).
    const int peds = std::min(w.pedestrians, scene->layout->max_pedestrians);
    if (!done.insert({w.layout, peds}).second) continue;
    // The bench owns the scene (BuildScene made it non-const): switching the search is safe between runs.
    auto& obstacles = const_cast<ped::OrcaObstacles&>(scene->obstacles);
    auto& router = const_cast<ped::PedestrianRouter&>(scene->router);
    struct Run {
      std::unique_ptr<env::NavEnv> env;
      Rng rng{1};
      long episodes = 0, t = 0;
      double total_s = 0.0, reset_s = 0.0;
    };
    Run runs[2];  // 0: scan, 1: index
    for (Run& r : runs) {
      r.env = std::make_unique<env::NavEnv>(scene, config);
      r.env->EnableProfile(true);
    }
    runs[0].env->SetReferenceReset(true);
    const long round = 5000;
    for (long done_steps = 0; done_steps < steps; done_steps += round) {
      for (int k = 0; k < 2; ++k) {
        if (search != "both" && search != (k == 0 ? "scan" : "index")) continue;
        Run& r = runs[k];
        obstacles.set_indexed(k == 1);
        router.set_memoised(k == 1);
        const long until = std::min(steps, done_steps + round);
        const auto start = std::chrono::steady_clock::now();
        for (; r.t < until; ++r.t) {
          if (r.env->Done() || r.t == 0) {
            const auto r0 = std::chrono::steady_clock::now();
            if (Status s = r.env->Reset(r.rng.Next(), peds); !s.ok()) {
              std::fprintf(stderr, "%s\n", s.message().c_str());
              return 1;
            }
            r.reset_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
            ++r.episodes;
          }
          // Mostly forward, turning at random: episodes last long enough to meet pedestrians.
          r.env->Step({r.rng.Uniform(0.2, 1.0), r.rng.Uniform(-0.5, 0.5)});
        }
        r.total_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      }
    }
    obstacles.set_indexed(true);
    router.set_memoised(true);
    for (int k = 0; k < 2; ++k) {
      if (search != "both" && search != (k == 0 ? "scan" : "index")) continue;  // not run
      const Run& run = runs[k];
      const auto& p = run.env->GetProfile();
      const double us = 1e6 / static_cast<double>(p.steps);
      const double total = run.total_s, reset_s = run.reset_s;
      const long episodes = run.episodes;
      const char* mode = k == 0 ? "scan" : "index";
      nlohmann::json r = {{"layout", w.layout},
                          {"pedestrians", peds},
                          {"edge_search", mode},
                          {"edges", obstacles.num_edges()},
                          {"steps", steps},
                          {"episodes", episodes},
                          {"steps_per_second", steps / total},
                          {"steps_per_second_without_resets", steps / (total - reset_s)},
                          {"us_per_step", {{"pedestrians", p.pedestrians * us}, {"robot", p.robot * us},
                                           {"physics", p.physics * us}, {"lidar", p.lidar * us},
                                           {"rest", p.rest * us}}},
                          {"ms_per_reset", 1e3 * reset_s / episodes},
                          {"ms_scene_build", scene_ms}};
      if (k == 1 && search == "both") {
        const auto& q = runs[0].env->GetProfile();
        r["pedestrians_index_over_scan"] = (p.pedestrians / p.steps) / (q.pedestrians / q.steps);
        r["without_resets_index_over_scan"] =
            (steps / (total - reset_s)) / (steps / (runs[0].total_s - runs[0].reset_s));
      }
      results.push_back(r);
      if (!json) {
        std::printf("%-8s %2d peds %-5s: %8.0f steps/s (%8.0f without resets)  per step us: peds %6.2f robot %.2f "
                    "physics %.2f lidar %.2f rest %.2f; reset %.2f ms; scene build %.0f ms\n",
                    w.layout, peds, mode, steps / total, steps / (total - reset_s), p.pedestrians * us, p.robot * us,
                    p.physics * us, p.lidar * us, p.rest * us, 1e3 * reset_s / episodes, scene_ms);
      }
    }
  }
  if (json) bench::PrintJson("bench_sim", results);
  return 0;
}
