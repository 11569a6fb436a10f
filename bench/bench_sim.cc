// bench_sim: environment steps per second on one core, with the cost split into the step's phases.
//
//   build/bench/bench_sim [--json] [--steps N] [--layout NAME]
//
// Random actions (seeded), auto-reset at episode end (resets are counted in the wall-clock but not in the
// phase split). Workloads: WALLS-A, WALLS-H and WALLS-I with 6 and 16 pedestrians.
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/rng.h"
#include "core/env/nav_env.h"
#include "core/layout/layout.h"

namespace {

std::string CpuName() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  }
  return "unknown";
}

}  // namespace

int main(int argc, char** argv) {
  using namespace socnav;
  bool json = false;
  long steps = 200000;
  std::string only;  // --layout NAME: that layout's workloads only
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) json = true;
    else if (!std::strcmp(argv[i], "--steps") && i + 1 < argc) steps = std::atol(argv[++i]);
    else if (!std::strcmp(argv[i], "--layout") && i + 1 < argc) only = argv[++i];
    else {
      std::fprintf(stderr, "usage: bench_sim [--json] [--steps N] [--layout NAME]\n");
      return 2;
    }
  }
  struct Workload { const char* layout; int pedestrians; };
  const Workload workloads[] = {{"WALLS-A", 6}, {"WALLS-A", 16}, {"WALLS-H", 6}, {"WALLS-H", 16},
                                {"WALLS-I", 6}, {"WALLS-I", 16}};
  nlohmann::json results = nlohmann::json::array();
  std::set<std::pair<std::string, int>> done;
  for (const Workload& w : workloads) {
    if (!only.empty() && only != w.layout) continue;
    auto layout = layout::LoadNamed(w.layout);
    if (!layout.ok()) {
      std::fprintf(stderr, "%s\n", layout.status().message().c_str());
      return 1;
    }
    env::EnvConfig config;
    auto scene = env::BuildScene(*layout, config);
    if (!scene.ok()) {
      std::fprintf(stderr, "%s\n", scene.status().message().c_str());
      return 1;
    }
    // A layout that allows fewer runs at its maximum, once (WALLS-A allows 4, WALLS-H 12).
    const int peds = std::min(w.pedestrians, (*layout)->max_pedestrians);
    if (!done.insert({w.layout, peds}).second) continue;
    env::NavEnv env(*scene, config);
    env.EnableProfile(true);
    Rng rng(1);
    long episodes = 0;
    double reset_s = 0.0;
    const auto start = std::chrono::steady_clock::now();
    for (long t = 0; t < steps; ++t) {
      if (env.Done() || t == 0) {
        const auto r0 = std::chrono::steady_clock::now();
        if (Status s = env.Reset(rng.Next(), peds); !s.ok()) {
          std::fprintf(stderr, "%s\n", s.message().c_str());
          return 1;
        }
        reset_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - r0).count();
        ++episodes;
      }
      // Mostly forward, turning at random: episodes last long enough to meet pedestrians.
      env.Step({rng.Uniform(0.2, 1.0), rng.Uniform(-0.5, 0.5)});
    }
    const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const auto& p = env.GetProfile();
    const double us = 1e6 / static_cast<double>(p.steps);
    nlohmann::json r = {{"layout", w.layout},
                        {"pedestrians", peds},
                        {"steps", steps},
                        {"episodes", episodes},
                        {"steps_per_second", steps / total},
                        {"steps_per_second_without_resets", steps / (total - reset_s)},
                        {"us_per_step", {{"pedestrians", p.pedestrians * us}, {"robot", p.robot * us},
                                         {"physics", p.physics * us}, {"lidar", p.lidar * us},
                                         {"rest", p.rest * us}}},
                        {"ms_per_reset", 1e3 * reset_s / episodes}};
    results.push_back(r);
    if (!json) {
      std::printf("%-8s %2d peds: %8.0f steps/s (%8.0f without resets)  per step us: peds %.2f robot %.2f physics %.2f "
                  "lidar %.2f rest %.2f; reset %.2f ms\n",
                  w.layout, peds, steps / total, steps / (total - reset_s), p.pedestrians * us, p.robot * us,
                  p.physics * us, p.lidar * us, p.rest * us, 1e3 * reset_s / episodes);
    }
  }
  if (json) {
    nlohmann::json out = {{"machine", {{"cpu", CpuName()}, {"cores", std::thread::hardware_concurrency()}}},
                          {"benchmark", "bench_sim"},
                          {"results", results}};
    std::printf("%s\n", out.dump(2).c_str());
  }
  return 0;
}
