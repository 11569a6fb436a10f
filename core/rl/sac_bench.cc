// bench_sac: SAC update time and batch-1 actor forward (torch module vs the Eigen actor of policy.json) for
// the lidar heads and widths we considered. Prints one JSON object with --json, a table otherwise.
//   bench_sac [--json] [--updates N] [--threads 1,2]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/eval/mlp_actor.h"
#include "core/rl/sac.h"

using namespace socnav;
using Clock = std::chrono::steady_clock;

int main(int argc, char** argv) {
  bool json = false;
  int updates = 60;
  std::vector<int> threads = {1, 2};
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) json = true;
    else if (!std::strcmp(argv[i], "--updates") && i + 1 < argc) updates = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) {
      threads.clear();
      for (char* t = std::strtok(argv[++i], ","); t; t = std::strtok(nullptr, ",")) threads.push_back(std::atoi(t));
    }
  }
  rl::NetSpec spec;
  spec.obs_dim = 143;
  spec.lidar_offset = 3;
  spec.lidar_beams = 128;
  spec.action_low = {-0.2, -0.5};
  spec.action_high = {1.0, 0.5};
  struct Case { const char* head; int hidden; int batch; double lidar_near; };
  // The paper-sized networks, then the T1 benchmark's (the defaults: batch 128, 2 x 128, near features).
  const std::vector<Case> cases = {{"mlp", 256, 256, 0.0}, {"conv", 256, 256, 0.0}, {"mlp", 128, 128, 0.0},
                                   {"mlp", 128, 128, 0.5}};
  rl::ReplayBuffer buf(4096, spec.obs_dim, 2);
  Rng data(1);
  std::vector<float> o(spec.obs_dim), o2(spec.obs_dim);
  for (int k = 0; k < 4096; ++k) {
    for (auto& x : o) x = static_cast<float>(data.Uniform());
    for (auto& x : o2) x = static_cast<float>(data.Uniform());
    float a[2] = {static_cast<float>(data.Uniform(-1, 1)), static_cast<float>(data.Uniform(-1, 1))};
    buf.Add(o.data(), a, static_cast<float>(data.Uniform()), o2.data(), false);
  }
  nlohmann::json results = nlohmann::json::array();
  for (int t : threads) {
    rl::SetTorchThreads(t);
    for (const Case& c : cases) {
      rl::SacConfig config;
      config.lidar_head = c.head;
      config.hidden = c.hidden;
      config.batch_size = c.batch;
      config.lidar_near = c.lidar_near;
      rl::SacAgent agent(config, spec, 1);
      Rng rng(2);
      rl::Batch b;
      std::vector<double> ms;
      for (int i = 0; i < updates + 10; ++i) {
        buf.Sample(c.batch, rng, &b);
        auto t0 = Clock::now();
        agent.Update(b, rng);
        if (i >= 10) ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
      }
      std::sort(ms.begin(), ms.end());
      // Batch-1 deterministic forward: torch module vs Eigen.
      float act[2];
      const int reps = 2000;
      auto t0 = Clock::now();
      for (int i = 0; i < reps; ++i) agent.ActDeterministic(o.data(), 1, act);
      const double torch_us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / reps;
      auto actor = eval::MlpActor::FromJson(agent.ExportPolicyJson({}));
      double eigen_us = -1, checksum = 0;
      if (actor.ok()) {
        t0 = Clock::now();
        for (int i = 0; i < reps; ++i) checksum += actor->Act(o.data())[0];
        eigen_us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / reps;
      }
      nlohmann::json r = {{"threads", t},
                          {"lidar_head", c.head},
                          {"hidden", c.hidden},
                          {"batch_size", c.batch},
                          {"lidar_near", c.lidar_near},
                          {"update_ms_median", ms[ms.size() / 2]},
                          {"update_ms_p90", ms[ms.size() * 9 / 10]},
                          {"actor_forward_us_torch", torch_us},
                          {"actor_forward_us_eigen", eigen_us}};
      results.push_back(r);
      if (!json) {
        std::printf("threads %d  %-4s h%-4d batch %-4d near %.1f  update median %6.2f ms  p90 %6.2f ms  actor torch %5.1f us  "
                    "eigen %5.1f us%s\n",
                    t, c.head, c.hidden, c.batch, c.lidar_near, ms[ms.size() / 2], ms[ms.size() * 9 / 10], torch_us, eigen_us,
                    checksum == 12345.0 ? " " : "");
      }
    }
  }
  if (json) {
    nlohmann::json out = {{"machine", "2-core shared dev VM, Debian 12, libtorch 1.13.1 CPU, OpenBLAS (OpenMP)"},
                          {"results", results}};
    std::printf("%s\n", out.dump(2).c_str());
  }
  return 0;
}
