// bench_sac: SAC update time of both engines (sac.engine "torch": libtorch autograd and optimisers; "fused":
// core/rl/sac_fused.h) beside the floor, and the batch-1 actor forward (torch module vs the Eigen actor of
// policy.json). Prints one JSON object with --json, a table otherwise. With one thread the fused engine is
// also timed on two lanes (SacAgent::SetLanes: its two critics side by side), checked to end with the same
// weights as on one.
//   bench_sac [--json] [--updates N] [--threads 1,2] [--cases t1|all] [--only fused]
// (--only fused: the fused engine alone, for a profiler.)
//
// The floor: the GEMMs of one update's forward and backward passes as the torch engine runs them (every
// Linear's forward; dW of every trained layer; dX wherever autograd needs it, including the whole first-layer
// dX of a critic in the actor loss), through the same BLAS with the same threads, with no framework around them:
// one sgemm call per product on preallocated buffers. The fused engine needs a subset of these products (only
// the action columns of that first-layer dX), also timed ("fused GEMMs"). Engines and floors are measured in
// alternating rounds, so that a change of machine load hits all of them alike.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/eval/mlp_actor.h"
#include "core/rl/sac.h"
#include "core/rl/sac_fused.h"

using namespace socnav;
using Clock = std::chrono::steady_clock;

namespace {

struct GemmShape {
  bool ta, tb;
  int m, n, k;
};

// The products of one update (sac.h's four steps) for batch b, actor width ha, critic width hc, hidden layers
// l, features f. full_first_dx: the torch engine's autograd computes the critics' whole first-layer input
// gradient in the actor loss; the fused engine only its action columns.
std::vector<GemmShape> UpdateGemms(int b, int ha, int hc, int layers, int f, bool full_first_dx) {
  const int a = rl::kActDim;
  std::vector<GemmShape> g;
  auto fwd = [&](int in, int out) { g.push_back({false, true, b, out, in}); };
  auto dw = [&](int in, int out) { g.push_back({true, false, out, in, b}); };
  auto dx = [&](int in, int out) { g.push_back({false, false, b, in, out}); };
  auto actor_fwd = [&] {
    fwd(f, ha);
    for (int i = 1; i < layers; ++i) fwd(ha, ha);
    fwd(ha, a);
    fwd(ha, a);
  };
  auto critic_fwd = [&] {
    if (full_first_dx) {
      fwd(f + a, hc);
    } else {
      fwd(f, hc);
      fwd(a, hc);
    }
    for (int i = 1; i < layers; ++i) fwd(hc, hc);
    fwd(hc, 1);
  };
  // Target: actor on o', both target critics.
  actor_fwd();
  critic_fwd();
  critic_fwd();
  // Critic loss: both critics forward and backward (dW everywhere, dX above the first layer).
  for (int q = 0; q < 2; ++q) critic_fwd();
  for (int q = 0; q < 2; ++q) {
    dw(hc, 1);
    dx(hc, 1);
    for (int i = 1; i < layers; ++i) {
      dw(hc, hc);
      dx(hc, hc);
    }
    if (full_first_dx) {
      dw(f + a, hc);
    } else {
      dw(f, hc);
      dw(a, hc);
    }
  }
  // Actor loss: actor and both critics forward; dX back through the critics; dW and dX through the actor.
  actor_fwd();
  for (int q = 0; q < 2; ++q) critic_fwd();
  for (int q = 0; q < 2; ++q) {
    dx(hc, 1);
    for (int i = 1; i < layers; ++i) dx(hc, hc);
    dx(full_first_dx ? f + a : a, hc);
  }
  for (int head = 0; head < 2; ++head) {
    dw(ha, a);
    dx(ha, a);
  }
  for (int i = 1; i < layers; ++i) {
    dw(ha, ha);
    dx(ha, ha);
  }
  dw(f, ha);
  return g;
}

double Flops(const std::vector<GemmShape>& g) {
  double s = 0;
  for (const auto& x : g) s += 2.0 * x.m * x.n * x.k;
  return s;
}

// Runs the products once on preallocated operands; returns milliseconds.
double TimeGemms(const std::vector<GemmShape>& g, std::vector<float>& a, std::vector<float>& b, std::vector<float>& c) {
  auto t0 = Clock::now();
  for (const auto& x : g) {
    const int lda = x.ta ? x.m : x.k, ldb = x.tb ? x.k : x.n;
    rl::fused::Gemm(x.ta, x.tb, x.m, x.n, x.k, 1.0f, a.data(), lda, b.data(), ldb, 0.0f, c.data(), x.n);
  }
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
double P90(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() * 9 / 10];
}

}  // namespace

int main(int argc, char** argv) {
  bool json = false, all = true, only_fused = false;
  int updates = 60;
  std::vector<int> threads = {1, 2};
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) json = true;
    else if (!std::strcmp(argv[i], "--updates") && i + 1 < argc) updates = std::max(10, std::atoi(argv[++i]));
    else if (!std::strcmp(argv[i], "--cases") && i + 1 < argc) all = std::strcmp(argv[++i], "t1") != 0;
    else if (!std::strcmp(argv[i], "--only") && i + 1 < argc && !std::strcmp(argv[i + 1], "fused")) only_fused = ++i;
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) {
      threads.clear();
      for (char* t = std::strtok(argv[++i], ","); t; t = std::strtok(nullptr, ",")) threads.push_back(std::atoi(t));
    } else {
      std::fprintf(stderr, "usage: bench_sac [--json] [--updates N] [--threads 1,2] [--cases t1|all] [--only fused]\n");
      return 2;
    }
  }
  rl::NetSpec spec;
  spec.obs_dim = 143;
  spec.lidar_offset = 3;
  spec.lidar_beams = 128;
  spec.action_low = {-0.2, -0.5};
  spec.action_high = {1.0, 0.5};
  struct Case {
    const char* head;
    int hidden;
    int batch;
    double lidar_near;
    const char* critic_norm = "none";
    int critic_hidden = 0;
  };
  // The T1 benchmark's configuration (the defaults) first, then the paper-sized networks (the last two with
  // layer-normalised critics, sac.critic_norm, and the last with critics twice as wide, sac.critic_hidden).
  std::vector<Case> cases = {{"mlp", 128, 128, 0.5}};
  if (all) {
    cases.push_back({"mlp", 128, 128, 0.0});
    cases.push_back({"mlp", 256, 256, 0.5});
    cases.push_back({"mlp", 256, 256, 0.0});
    cases.push_back({"conv", 256, 256, 0.0});
    cases.push_back({"conv", 256, 256, 0.5});
    cases.push_back({"mlp", 256, 256, 0.5, "layer"});
    cases.push_back({"mlp", 256, 256, 0.5, "layer", 512});
  }
  rl::ReplayBuffer buf(4096, spec.obs_dim, 2);
  Rng data(1);
  std::vector<float> o(spec.obs_dim), o2(spec.obs_dim);
  for (int k = 0; k < 4096; ++k) {
    for (auto& x : o) x = static_cast<float>(data.Uniform());
    for (auto& x : o2) x = static_cast<float>(data.Uniform());
    float a[2] = {static_cast<float>(data.Uniform(-1, 1)), static_cast<float>(data.Uniform(-1, 1))};
    buf.Add(o.data(), a, static_cast<float>(data.Uniform()), o2.data(), false);
  }
  std::vector<float> ga(1 << 20), gb(1 << 20), gc(1 << 20);
  for (size_t i = 0; i < ga.size(); ++i) {
    ga[i] = static_cast<float>(data.Uniform(-1, 1));
    gb[i] = static_cast<float>(data.Uniform(-1, 1));
  }
  nlohmann::json results = nlohmann::json::array();
  for (int t : threads) {
    rl::SetTorchThreads(t);
    for (const Case& c : cases) {
      const bool conv = !std::strcmp(c.head, "conv");
      rl::SacConfig config;
      config.lidar_head = c.head;
      config.hidden = c.hidden;
      config.batch_size = c.batch;
      config.lidar_near = c.lidar_near;
      config.critic_norm = c.critic_norm;
      config.critic_hidden = c.critic_hidden;
      const int critic_width = config.CriticWidth();
      config.engine = "torch";
      rl::SacAgent old_agent(config, spec, 1);
      config.engine = "fused";
      rl::SacAgent new_agent(config, spec, 1);
      // With one torch thread, the fused engine also on two lanes (its critics side by side): what a training
      // job alone on the machine runs.
      rl::SacAgent lanes_agent(config, spec, 1);
      const bool two_lanes = t == 1 && lanes_agent.SetLanes(2) == 2;
      if (only_fused) {
        Rng rng(2);
        rl::Batch b;
        std::vector<double> ms;
        for (int i = 0; i < updates; ++i) {
          buf.Sample(c.batch, rng, &b);
          auto t0 = Clock::now();
          new_agent.Update(b, rng);
          ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        }
        std::printf("threads %d  %-4s h%-3d q%-4d batch %-3d near %.1f norm %-5s | fused %6.2f ms\n", t, c.head,
                    c.hidden, critic_width, c.batch, c.lidar_near, c.critic_norm, Median(ms));
        continue;
      }
      // The floor counts the trunks' GEMMs; with the conv head its convolutions are not in it.
      const int feat = conv ? spec.obs_dim - spec.lidar_beams + config.conv_features
                            : spec.obs_dim + (c.lidar_near > 0 ? spec.lidar_beams : 0);
      const auto floor_gemms = UpdateGemms(c.batch, c.hidden, critic_width, config.hidden_layers, feat, true);
      const auto fused_gemms = UpdateGemms(c.batch, c.hidden, critic_width, config.hidden_layers, feat, false);
      Rng rng_old(2), rng_new(2), rng_lanes(2);
      rl::Batch b;
      std::vector<double> old_ms, new_ms, lanes_ms, floor_ms, fused_floor_ms;
      // Warm-up, then rounds of 10 of each, alternating.
      for (int i = 0; i < 5; ++i) {
        buf.Sample(c.batch, rng_old, &b);
        old_agent.Update(b, rng_old);
        buf.Sample(c.batch, rng_new, &b);
        new_agent.Update(b, rng_new);
        if (two_lanes) {
          buf.Sample(c.batch, rng_lanes, &b);
          lanes_agent.Update(b, rng_lanes);
        }
        TimeGemms(floor_gemms, ga, gb, gc);
      }
      for (int round = 0; round < (updates + 9) / 10; ++round) {
        for (int i = 0; i < 10; ++i) {
          buf.Sample(c.batch, rng_old, &b);
          auto t0 = Clock::now();
          old_agent.Update(b, rng_old);
          old_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        }
        for (int i = 0; i < 10; ++i) {
          buf.Sample(c.batch, rng_new, &b);
          auto t0 = Clock::now();
          new_agent.Update(b, rng_new);
          new_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
        }
        if (two_lanes) {
          for (int i = 0; i < 10; ++i) {
            buf.Sample(c.batch, rng_lanes, &b);
            auto t0 = Clock::now();
            lanes_agent.Update(b, rng_lanes);
            lanes_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
          }
        }
        for (int i = 0; i < 10; ++i) floor_ms.push_back(TimeGemms(floor_gemms, ga, gb, gc));
        for (int i = 0; i < 10; ++i) fused_floor_ms.push_back(TimeGemms(fused_gemms, ga, gb, gc));
      }
      // Batch-1 deterministic forward: torch module vs Eigen.
      float act[2];
      const int reps = 2000;
      auto t0 = Clock::now();
      for (int i = 0; i < reps; ++i) old_agent.ActDeterministic(o.data(), 1, act);
      const double torch_us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / reps;
      auto actor = eval::MlpActor::FromJson(old_agent.ExportPolicyJson({}));
      double eigen_us = -1, checksum = 0;
      if (actor.ok()) {
        t0 = Clock::now();
        for (int i = 0; i < reps; ++i) checksum += actor->Act(o.data())[0];
        eigen_us = std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / reps;
      }
      const double floor = Median(floor_ms), fused_floor = Median(fused_gemms.empty() ? floor_ms : fused_floor_ms);
      const double old_med = Median(old_ms), new_med = Median(new_ms);
      nlohmann::json r = {{"threads", t},
                          {"lidar_head", c.head},
                          {"hidden", c.hidden},
                          {"critic_hidden", critic_width},
                          {"batch_size", c.batch},
                          {"lidar_near", c.lidar_near},
                          {"critic_norm", c.critic_norm},
                          {"floor_ms", floor},
                          {"floor_gemms", floor_gemms.size()},
                          {"floor_gflops", Flops(floor_gemms) / floor * 1e-6},
                          {"fused_gemms_ms", fused_floor},
                          {"torch_update_ms_median", old_med},
                          {"torch_update_ms_p90", P90(old_ms)},
                          {"torch_over_floor", old_med / floor},
                          {"actor_forward_us_torch", torch_us},
                          {"actor_forward_us_eigen", eigen_us}};
      r["fused_update_ms_median"] = new_med;
      r["fused_update_ms_p90"] = P90(new_ms);
      r["fused_over_floor"] = new_med / floor;
      r["fused_over_torch"] = new_med / old_med;
      if (two_lanes) {
        r["fused_2lanes_update_ms_median"] = Median(lanes_ms);
        r["fused_2lanes_over_fused"] = Median(lanes_ms) / new_med;
        r["fused_2lanes_same_weights"] = lanes_agent.Parameters("actor") == new_agent.Parameters("actor");
      }
      results.push_back(r);
      if (!json) {
        std::printf("threads %d  %-4s h%-3d q%-4d batch %-3d near %.1f norm %-5s | floor %6.2f ms (%2zu GEMMs, %5.1f "
                    "GFLOP/s; fused's %6.2f) | torch %6.2f ms = %4.2fx floor",
                    t, c.head, c.hidden, critic_width, c.batch, c.lidar_near, c.critic_norm, floor, floor_gemms.size(),
                    Flops(floor_gemms) / floor * 1e-6, fused_floor, old_med, old_med / floor);
        std::printf(" | fused %6.2f ms = %4.2fx floor, %4.2fx torch", new_med, new_med / floor, new_med / old_med);
        if (two_lanes) {
          std::printf(" | 2 lanes %6.2f ms = %4.2fx fused%s", Median(lanes_ms), Median(lanes_ms) / new_med,
                      lanes_agent.Parameters("actor") == new_agent.Parameters("actor") ? "" : " (WEIGHTS DIFFER)");
        }
        std::printf(" | actor torch %5.1f us eigen %5.1f us%s\n", torch_us, eigen_us, checksum == 12345.0 ? " " : "");
        std::fflush(stdout);
      }
    }
  }
  if (json) {
    std::time_t now = std::time(nullptr);
    char when[32];
    std::strftime(when, sizeof(when), "%Y-%m-%d %H:%M UTC", std::gmtime(&now));
    nlohmann::json out = {{"machine", "2-core shared dev VM, Debian 12, libtorch 1.13.1 CPU, OpenBLAS 0.3.21 (OpenMP)"},
                          {"when", when},
                          {"updates_per_engine", updates},
                          {"results", results}};
    std::printf("%s\n", out.dump(2).c_str());
  }
  return 0;
}
