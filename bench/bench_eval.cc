// bench_eval: evaluation episodes per second, the optimised code beside the reference path in one run.
//
//   build/bench/bench_eval [--json] [--episodes N] [--rounds R] [--policy PATH] [--only sac|ros-nav]
//                          [--variant all|both|reference|current|unguided]   (one variant: for profiling)
//
// Workloads: the SAC actor of models/t1/policy.json and the ROS-NAV baseline on WALLS-H with 6 pedestrians
// and WALLS-I with 16, the default (paper) pedestrian profile, episodes on the evaluation protocol's seeds
// (root seed 1, run 0). Each workload runs its episodes through the reference path (ROS-NAV's original
// implementation; NavEnv's reset without the per-scene caches) and through today's, and ROS-NAV's also
// through today's with the full Dijkstra in place of the goal-directed search ("unguided",
// RosNavParams::guided_search = false), alternating in rounds so that load changes hit all. They must meet
// the same episodes with the same outcomes, steps and returns: the bench prints whether they did (and exits
// 1 when not). --variant both: reference and current only; unguided: the ROS-NAV workloads alone.
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/bench_common.h"
#include "core/baselines/baselines.h"
#include "core/baselines/ros_nav.h"
#include "core/env/nav_env.h"
#include "core/env/scene.h"
#include "core/eval/episode_seeds.h"
#include "core/eval/eval_job.h"
#include "core/eval/policy.h"
#include "core/layout/layout.h"

namespace {


double LoadAverage() {
  std::ifstream in("/proc/loadavg");
  double l = -1;
  in >> l;
  return l;
}

struct Episode {
  int outcome = -1;
  long steps = 0;
  double ret = 0.0;
  bool operator==(const Episode& o) const { return outcome == o.outcome && steps == o.steps && ret == o.ret; }
};

}  // namespace

int main(int argc, char** argv) {
  using namespace socnav;
  bool json = false;
  int episodes = 60, rounds = 3;
  std::string policy_path = "models/t1/policy.json", only, variant = "all";
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) json = true;
    else if (!std::strcmp(argv[i], "--episodes") && i + 1 < argc) episodes = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--rounds") && i + 1 < argc) rounds = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--policy") && i + 1 < argc) policy_path = argv[++i];
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc) only = argv[++i];
    else if (!std::strcmp(argv[i], "--variant") && i + 1 < argc) variant = argv[++i];
    else {
      std::fprintf(stderr,
                   "usage: bench_eval [--json] [--episodes N] [--rounds R] [--policy PATH] [--only sac|ros-nav]\n"
                   "                  [--variant all|both|reference|current|unguided]\n");
      return 2;
    }
  }
  if (episodes < 1 || rounds < 1 || rounds > episodes) {
    std::fprintf(stderr, "bench_eval: need episodes >= rounds >= 1\n");
    return 2;
  }
  if (variant != "all" && variant != "both" && variant != "reference" && variant != "current" &&
      variant != "unguided") {
    std::fprintf(stderr, "bench_eval: --variant must be all, both, reference, current or unguided (got \"%s\")\n",
                 variant.c_str());
    return 2;
  }
  if (only == "sac" && variant == "unguided") {
    std::fprintf(stderr, "bench_eval: --variant unguided runs ROS-NAV only; --only sac leaves nothing to run\n");
    return 2;
  }
  baselines::RegisterAll();
  struct Workload { const char* policy; const char* layout; int pedestrians; };
  const Workload workloads[] = {{"sac", "WALLS-H", 6}, {"sac", "WALLS-I", 16},
                                {"ros-nav", "WALLS-H", 6}, {"ros-nav", "WALLS-I", 16}};
  const double load_before = LoadAverage();
  nlohmann::json results = nlohmann::json::array();
  bool all_same = true;
  for (const Workload& w : workloads) {
    if (!only.empty() && only != w.policy) continue;
    env::EnvConfig config;
    const auto scene = bench::LoadScene(w.layout, config);
    if (!scene) return 1;
    // Variant 0: the reference path; 1: today's; 2: today's with the unguided search (ROS-NAV only).
    static const char* const kNames[3] = {"reference", "current", "unguided"};
    struct Variant {
      std::unique_ptr<env::NavEnv> env;
      std::unique_ptr<eval::Policy> policy;
      std::vector<Episode> episodes;
      double seconds = 0.0, reset_seconds = 0.0;
      long steps = 0;
    };
    const bool ros_nav = !std::strcmp(w.policy, "ros-nav");
    auto runs = [&](int k) {
      if (k == 2 && !ros_nav) return false;
      if (variant == "all") return true;
      if (variant == "both") return k < 2;
      return variant == kNames[k];
    };
    if (!runs(0) && !runs(1) && !runs(2)) continue;  // "unguided" is ROS-NAV's only
    Variant v[3];
    for (int k = 0; k < 3; ++k) {
      if (!runs(k)) continue;
      v[k].env = std::make_unique<env::NavEnv>(scene, config);
      v[k].env->SetReferenceReset(k == 0);
      if (!ros_nav) {
        auto p = eval::MakePolicy({{"type", "sac"}, {"path", policy_path}});
        if (!p.ok()) {
          std::fprintf(stderr, "%s\n", p.status().message().c_str());
          return 1;
        }
        v[k].policy = std::move(*p);
      } else {
        baselines::RosNavParams params;
        params.reference = k == 0;
        params.guided_search = k != 2;
        v[k].policy = std::make_unique<baselines::RosNavPolicy>(params);
      }
    }
    for (int r = 0; r < rounds; ++r) {
      const int from = episodes * r / rounds, to = episodes * (r + 1) / rounds;
      for (int k = 0; k < 3; ++k) {
        if (!runs(k)) continue;
        Variant& x = v[k];
        const auto t0 = std::chrono::steady_clock::now();
        for (int e = from; e < to; ++e) {
          const auto r0 = std::chrono::steady_clock::now();
          if (Status s = eval::ResetProtocolEpisode(*x.env, eval::EpisodeSeed(1, w.layout, w.pedestrians, 0, e), w.pedestrians);
              !s.ok()) {
            std::fprintf(stderr, "%s\n", s.message().c_str());
            return 1;
          }
          x.reset_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
          x.policy->BeginEpisode(*x.env);
          while (!x.env->Done()) x.env->Step(x.policy->Act(*x.env));
          x.policy->EndEpisode(*x.env);
          const env::EpisodeMetrics& m = x.env->Metrics();
          x.episodes.push_back({static_cast<int>(m.outcome), m.steps, m.episode_return});
          x.steps += m.steps;
        }
        x.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      }
    }
    int first = -1;
    bool same = true;
    for (int k = 0; k < 3; ++k) {
      if (!runs(k)) continue;
      if (first < 0) first = k;
      same = same && v[k].episodes == v[first].episodes;
    }
    all_same = all_same && same;
    int success = 0;
    for (const Episode& e : v[first].episodes) success += e.outcome == static_cast<int>(env::Outcome::kSuccess);
    nlohmann::json row = {{"policy", w.policy}, {"layout", w.layout}, {"pedestrians", w.pedestrians},
                          {"episodes", episodes}, {"success", success}, {"same_episodes", same}};
    for (int k = 0; k < 3; ++k) {
      if (!runs(k)) continue;
      const Variant& x = v[k];
      row[kNames[k]] = {{"episodes_per_second", episodes / x.seconds},
                        {"steps_per_second", x.steps / x.seconds},
                        {"ms_per_reset", 1e3 * x.reset_seconds / episodes},
                        {"mean_steps", static_cast<double>(x.steps) / episodes}};
    }
    if (runs(0) && runs(1)) row["speedup"] = v[0].seconds / v[1].seconds;
    if (runs(2) && runs(1)) row["speedup_vs_unguided"] = v[2].seconds / v[1].seconds;
    results.push_back(row);
    if (!json) {
      std::printf("%-7s %-7s %2d peds, %d episodes (%d successes), same episodes: %s\n", w.policy, w.layout,
                  w.pedestrians, episodes, success, same ? "yes" : "NO");
      for (int k = 0; k < 3; ++k) {
        if (!runs(k)) continue;
        const Variant& x = v[k];
        std::printf("   %-9s: %7.2f episodes/s  %8.0f steps/s  reset %.3f ms  %.1f steps/episode\n", kNames[k],
                    episodes / x.seconds, x.steps / x.seconds, 1e3 * x.reset_seconds / episodes,
                    static_cast<double>(x.steps) / episodes);
      }
      if (runs(0) && runs(1)) std::printf("   speed-up: %.2fx\n", v[0].seconds / v[1].seconds);
      if (runs(2) && runs(1)) std::printf("   speed-up over unguided: %.2fx\n", v[2].seconds / v[1].seconds);
      std::fflush(stdout);
    }
  }
  const double load_after = LoadAverage();
  if (json) {
    nlohmann::json out = {{"machine", {{"cpu", bench::CpuName()}, {"cores", std::thread::hardware_concurrency()},
                                       {"load_average_before", load_before}, {"load_average_after", load_after}}},
                          {"benchmark", "bench_eval"},
                          {"results", results}};
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    std::printf("load average: %.2f before, %.2f after\n", load_before, load_after);
  }
  return all_same ? 0 : 1;
}
