// bench_orca: the cost of one ORCA step alone, on the inputs a crowd really gives it.
//
//   build/bench/bench_orca [--json] [--steps N] [--layout NAME]
//
// For each workload a crowd walks the layout for N steps (episodes of 500 steps, pedestrians spawned afresh
// with seed 1's stream; the paper profile's robot agent, a participant with no wish to move, stands at the
// first route's start), and every ComputeOrcaVelocities call's agents are recorded. The recorded calls are
// then replayed in order, three times (the best is reported), and once more each call 20 times in a row
// (the branch predictor then knows every outcome: the gap between the two is what its misses cost). The
// checksum of the replayed velocities lets two builds be checked for the same output. `crowd_us` is the
// crowd's whole step while recording (goals, router, ORCA, holds), for comparison with bench_sim's phase.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/bench_common.h"
#include "core/base/rng.h"
#include "core/env/nav_env.h"
#include "core/ped/crowd.h"
#include "core/ped/orca.h"

namespace {

using namespace socnav;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// The velocities' bits folded into h, 64 bits at a time, with FNV-1a's prime.
uint64_t Mix(uint64_t h, const std::vector<geom::Vec2>& v) {
  for (const geom::Vec2& x : v) {
    uint64_t bits[2];
    std::memcpy(bits, x.data(), sizeof bits);
    for (uint64_t b : bits) h = (h ^ b) * 1099511628211ULL;
  }
  return h;
}

}  // namespace

int main(int argc, char** argv) {
  bool json = false;
  long steps = 40000;
  std::string only;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) json = true;
    else if (!std::strcmp(argv[i], "--steps") && i + 1 < argc) steps = std::max(1L, std::atol(argv[++i]));
    else if (!std::strcmp(argv[i], "--layout") && i + 1 < argc) only = argv[++i];
    else {
      std::fprintf(stderr, "usage: bench_orca [--json] [--steps N] [--layout NAME]\n");
      return 2;
    }
  }
  struct Workload { const char* layout; int pedestrians; };
  const Workload workloads[] = {{"WALLS-H", 6}, {"WALLS-H", 12}, {"WALLS-I", 16}, {"REAL-HOME", 6}};
  if (!bench::KnownWorkloadLayout(argv[0], only, workloads)) return 2;
  nlohmann::json results = nlohmann::json::array();
  for (const Workload& w : workloads) {
    if (!only.empty() && only != w.layout) continue;
    env::EnvConfig config;  // the paper profile
    const auto scene = bench::LoadScene(w.layout, config);
    if (!scene) return 1;
    const layout::Layout& lay = *scene->layout;
    const int peds = std::min(w.pedestrians, lay.max_pedestrians);
    if (lay.robot_routes.empty()) {
      std::fprintf(stderr, "%s: no robot route\n", w.layout);
      return 1;
    }
    const ped::CrowdParams crowd_params = env::CrowdParamsOf(config);
    ped::OrcaParams orca = crowd_params.orca;
    orca.max_neighbors = ped::MaxNeighborsFor(orca.max_neighbors, peds);
    ped::Crowd crowd(lay, scene->router, scene->obstacles, crowd_params);
    Rng rng(1);
    const geom::Vec2 robot_at = lay.robot_routes[0].start.centre;
    ped::OrcaAgent robot = env::ParticipantRobotAgent(config, robot_at, geom::Vec2::Zero());

    // Record.
    std::vector<std::vector<ped::OrcaAgent>> calls;
    calls.reserve(steps);
    double crowd_s = 0.0;
    for (long t = 0; t < steps; ++t) {
      if (t % 500 == 0) {
        if (Status s = crowd.Spawn(peds, robot_at, 1.0, rng); !s.ok()) {
          std::fprintf(stderr, "%s\n", s.message().c_str());
          return 1;
        }
        robot.velocity = geom::Vec2::Zero();
      }
      const auto a = Clock::now();
      crowd.ComputeVelocities(&robot, config.dt, rng, &robot.velocity);
      crowd_s += Seconds(a, Clock::now());
      calls.push_back(crowd.orca_agents());
      crowd.Advance(config.dt);
    }

    // Replay: in order (best of three), then each call 20 times in a row.
    std::vector<geom::Vec2> out;
    uint64_t checksum = 1469598103934665603ULL;
    double in_order_s = 1e300;
    for (int round = 0; round < 3; ++round) {
      const auto a = Clock::now();
      for (const auto& agents : calls) {
        ped::ComputeOrcaVelocities(agents, scene->obstacles, orca, config.dt, &out);
        if (round == 0) checksum = Mix(checksum, out);
      }
      in_order_s = std::min(in_order_s, Seconds(a, Clock::now()));
    }
    constexpr int kRepeat = 20;
    const auto a = Clock::now();
    for (const auto& agents : calls) {
      for (int k = 0; k < kRepeat; ++k) ped::ComputeOrcaVelocities(agents, scene->obstacles, orca, config.dt, &out);
    }
    const double repeated_s = Seconds(a, Clock::now()) / kRepeat;
    const double agents_per_call = peds + 1;  // every pedestrian and the robot are steered
    const double ns = 1e9 / (static_cast<double>(calls.size()) * agents_per_call);
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(checksum));
    nlohmann::json r = {{"layout", w.layout},
                        {"pedestrians", peds},
                        {"calls", calls.size()},
                        {"ns_per_agent_in_order", in_order_s * ns},
                        {"ns_per_agent_repeated", repeated_s * ns},
                        {"us_per_call_in_order", 1e6 * in_order_s / calls.size()},
                        {"crowd_us_per_step", 1e6 * crowd_s / calls.size()},
                        {"checksum", hex}};
    results.push_back(r);
    if (!json) {
      std::printf("%-10s %2d peds: ORCA %6.1f ns per agent in order, %6.1f repeated; %5.2f us a call, crowd step "
                  "%5.2f us; checksum %s\n",
                  w.layout, peds, in_order_s * ns, repeated_s * ns, 1e6 * in_order_s / calls.size(),
                  1e6 * crowd_s / calls.size(), hex);
    }
  }
  if (json) bench::PrintJson("bench_orca", results);
  return 0;
}
