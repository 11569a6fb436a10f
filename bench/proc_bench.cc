// proc_bench: the procedural test benchmark, and what procedural training sets cost the environment.
//
//   build/bench/proc_bench [--json] eval [--policy NAME=PATH|BASELINE]... [--layouts N] [--first SEED]
//                          [--episodes N] [--pedestrians N] [--seed S]
//   build/bench/proc_bench [--json] cost [--layouts N] [--envs N] [--steps N]
//
// eval: runs each policy (a policy.json actor, or a registered baseline such as ros-nav) on N generated
// layouts PROC-FIRST .. PROC-(FIRST+N-1) (default: the first 50 test layouts, seeds from 1000000, the
// evaluation family PROC-TEST-50), each for `episodes` episodes on the evaluation protocol's episode seeds
// (EpisodeSeed(seed, layout, pedestrians, run 0, k), as an eval job's run 0). Reports the distribution of
// the success rate S over layouts (median, IQR, 10th percentile, mean of the worst decile of layouts) and S by
// layout feature: the skeleton (L, T, X, U, hall), the narrowest door and the narrowest corridor.
// These are test layouts: report, do not tune on them.
//
// cost: generates the first N training layouts (PROC-1 ..), builds their scenes, then a VectorEnv of `envs`
// slots over them (one NavEnv per slot per layout, as the trainer does), and times generation, scene builds,
// and stepping with a random policy; prints the process's resident memory after each stage. Beside it, the
// same for T1 (three layouts).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/baselines/baselines.h"
#include "core/env/nav_env.h"
#include "core/env/vector_env.h"
#include "core/eval/episode_seeds.h"
#include "core/eval/eval_job.h"
#include "core/eval/policy.h"
#include "core/eval/stats.h"
#include "core/layout/layout.h"
#include "core/layout/procedural.h"

namespace {

using namespace socnav;
using Json = nlohmann::json;
using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

double RssMiB() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atof(line.c_str() + 6) / 1024.0;
  }
  return -1;
}

std::string DoorBin(const layout::ProcFeatures& f) {
  if (f.door_widths.empty()) return "no door";
  const double d = *std::min_element(f.door_widths.begin(), f.door_widths.end());
  if (d < 0.9) return "door 0.70-0.90 m";
  if (d < 1.1) return "door 0.90-1.10 m";
  return "door 1.10-1.40 m";
}
std::string CorridorBin(const layout::ProcFeatures& f) {
  const double w = *std::min_element(f.corridor_widths.begin(), f.corridor_widths.end());
  if (w < 1.8) return "corridor 1.2-1.8 m";
  if (w < 2.4) return "corridor 1.8-2.4 m";
  return "corridor 2.4-3.0 m";
}

int Usage() {
  std::fprintf(stderr,
               "usage: proc_bench [--json] eval [--policy NAME=PATH|BASELINE]... [--layouts N] [--first SEED]\n"
               "                  [--episodes N] [--pedestrians N] [--seed S]\n"
               "       proc_bench [--json] cost [--layouts N] [--envs N] [--steps N]\n");
  return 2;
}

int Eval(bool json, const std::vector<std::pair<std::string, std::string>>& policies, int n_layouts, uint64_t first,
         int episodes, int peds, uint64_t seed) {
  baselines::RegisterAll();
  struct LayoutRun {
    std::string name;
    layout::ProcFeatures features;
    std::shared_ptr<const env::Scene> scene;
  };
  std::vector<LayoutRun> layouts;
  const env::EnvConfig config;
  const auto t_gen = Clock::now();
  for (int i = 0; i < n_layouts; ++i) {
    const std::string name = layout::ProcName(first + i);
    auto g = layout::GenerateNamed(name);
    if (!g.ok()) return std::fprintf(stderr, "%s\n", g.status().message().c_str()), 1;
    auto named = layout::LoadNamed(name);  // the cached copy, as an eval job sees it
    if (!named.ok()) return std::fprintf(stderr, "%s\n", named.status().message().c_str()), 1;
    auto scene = env::BuildScene(*named, config);
    if (!scene.ok()) return std::fprintf(stderr, "%s\n", scene.status().message().c_str()), 1;
    layouts.push_back({name, g->features, *scene});
  }
  const double gen_s = Since(t_gen);
  Json out = {{"layouts", {{"first", layout::ProcName(first)}, {"count", n_layouts}}},
              {"episodes_per_layout", episodes}, {"pedestrians", peds},
              {"pedestrian_profile", config.pedestrians.profile}, {"seed", seed},
              {"generation_and_scenes_s", gen_s}, {"policies", Json::array()}};
  for (const auto& [pname, pspec] : policies) {
    const bool is_file = pspec.find(".json") != std::string::npos;
    auto made = eval::MakePolicy(is_file ? Json{{"type", "sac"}, {"path", pspec}} : Json{{"type", "baseline"}, {"name", pspec}});
    if (!made.ok()) return std::fprintf(stderr, "%s\n", made.status().message().c_str()), 1;
    eval::Policy& pi = **made;
    std::vector<double> s_all;
    std::map<std::string, std::vector<double>> by_feature;
    std::map<std::string, int> outcomes;
    Json per_layout = Json::array();
    const auto t0 = Clock::now();
    for (const LayoutRun& L : layouts) {
      env::NavEnv env(L.scene, config);
      int success = 0;
      for (int k = 0; k < episodes; ++k) {
        if (Status s = eval::ResetProtocolEpisode(env, eval::EpisodeSeed(seed, L.name, peds, 0, k), peds); !s.ok()) {
          return std::fprintf(stderr, "%s: %s\n", L.name.c_str(), s.message().c_str()), 1;
        }
        pi.BeginEpisode(env);
        while (!env.Done()) env.Step(pi.Act(env));
        pi.EndEpisode(env);
        const env::Outcome o = env.Metrics().outcome;
        success += o == env::Outcome::kSuccess;
        ++outcomes[env::OutcomeName(o)];
      }
      const double S = static_cast<double>(success) / episodes;
      s_all.push_back(S);
      by_feature["kind " + L.features.kind].push_back(S);
      by_feature[DoorBin(L.features)].push_back(S);
      by_feature[CorridorBin(L.features)].push_back(S);
      if (L.features.pillars + L.features.clutter > 0) by_feature["hall obstacles"].push_back(S);
      per_layout.push_back({{"layout", L.name}, {"S", S}, {"features", L.features.ToJson()}});
    }
    const double secs = Since(t0);
    Json features = Json::object();
    for (auto& [k, v] : by_feature) features[k] = eval::LayoutDistribution(v);
    out["policies"].push_back({{"policy", pname}, {"spec", pspec}, {"S", eval::LayoutDistribution(s_all)},
                               {"by_feature", features}, {"outcomes", outcomes}, {"episodes_per_s", layouts.size() * episodes / secs},
                               {"per_layout", per_layout}});
  }
  if (json) {
    std::printf("%s\n", out.dump(1).c_str());
    return 0;
  }
  std::printf("procedural benchmark: %d layouts from %s, %d episodes each, %d pedestrians (generation + scenes %.1f s)\n",
              n_layouts, layout::ProcName(first).c_str(), episodes, peds, gen_s);
  for (const Json& p : out["policies"]) {
    const Json& d = p["S"];
    std::printf("\n%s: S over layouts: mean %.3f  median %.3f  IQR [%.3f, %.3f]  p10 %.3f  worst-decile mean %.3f  min %.3f"
                "  (%.1f episodes/s)\n",
                p["policy"].get<std::string>().c_str(), d["mean"].get<double>(), d["median"].get<double>(),
                d["q25"].get<double>(), d["q75"].get<double>(), d["p10"].get<double>(),
                d["worst_decile_mean"].get<double>(), d["min"].get<double>(), p["episodes_per_s"].get<double>());
    std::printf("  outcomes: %s\n", p["outcomes"].dump().c_str());
    for (auto it = p["by_feature"].begin(); it != p["by_feature"].end(); ++it) {
      std::printf("  %-22s %3d layouts  mean %.3f  median %.3f  p10 %.3f\n", it.key().c_str(),
                  it.value()["layouts"].get<int>(), it.value()["mean"].get<double>(),
                  it.value()["median"].get<double>(), it.value()["p10"].get<double>());
    }
  }
  return 0;
}

Json CostOf(const std::vector<std::string>& names, int envs, int steps) {
  const double rss0 = RssMiB();
  const env::EnvConfig config;
  auto t = Clock::now();
  std::vector<std::shared_ptr<const layout::Layout>> layouts;
  for (const auto& n : names) {
    auto l = layout::LoadNamed(n);
    if (!l.ok()) return {{"error", l.status().message()}};
    layouts.push_back(*l);
  }
  const double load_s = Since(t);
  const double rss_layouts = RssMiB();
  t = Clock::now();
  std::vector<std::shared_ptr<const env::Scene>> scenes;
  for (const auto& l : layouts) {
    auto s = env::BuildScene(l, config);
    if (!s.ok()) return {{"error", s.status().message()}};
    scenes.push_back(*s);
  }
  const double scene_s = Since(t);
  const double rss_scenes = RssMiB();
  t = Clock::now();
  env::VectorEnv vec(scenes, envs, config, 1);
  if (Status s = vec.Reset(); !s.ok()) return {{"error", s.message()}};
  const double vec_s = Since(t);
  const double rss_vec = RssMiB();
  Rng rng(7);
  std::vector<env::Action> actions(envs);
  long episodes = 0;
  t = Clock::now();
  for (int k = 0; k < steps; ++k) {
    for (auto& a : actions) a = {rng.Uniform(0.0, 1.0), rng.Uniform(-1.0, 1.0)};
    if (Status s = vec.Step(actions); !s.ok()) return {{"error", s.message()}};
    for (int i = 0; i < envs; ++i) episodes += vec.Finished(i) != nullptr;
  }
  const double step_s = Since(t);
  return {{"layouts", names.size()},
          {"load_s", load_s},
          {"scenes_s", scene_s},
          {"vector_env_s", vec_s},
          {"rss_mib", {{"start", rss0}, {"layouts", rss_layouts}, {"scenes", rss_scenes}, {"vector_env", rss_vec}}},
          {"env_steps_per_s", static_cast<double>(steps) * envs / step_s},
          {"episodes", episodes}};
}

int Cost(bool json, int n_layouts, int envs, int steps) {
  std::vector<std::string> proc;
  for (int i = 0; i < n_layouts; ++i) proc.push_back(layout::ProcName(layout::kProcTrainFirst + i));
  const Json t1 = CostOf(layout::TrainingSet("T1"), envs, steps);
  const Json p = CostOf(proc, envs, steps);
  const Json out = {{"envs", envs}, {"steps", steps}, {"T1", t1}, {"PROC", p}};
  if (json) {
    std::printf("%s\n", out.dump(1).c_str());
    return 0;
  }
  for (const char* k : {"T1", "PROC"}) {
    const Json& c = out[k];
    if (c.contains("error")) {
      std::printf("%s: %s\n", k, c["error"].get<std::string>().c_str());
      continue;
    }
    std::printf("%-5s %3d layouts: load %.2f s, scenes %.2f s, vector env (%d slots) %.2f s; RSS %.0f -> %.0f -> %.0f"
                " -> %.0f MiB; %.0f env steps/s (random actions, %ld episodes)\n",
                k, c["layouts"].get<int>(), c["load_s"].get<double>(), c["scenes_s"].get<double>(), envs,
                c["vector_env_s"].get<double>(), c["rss_mib"]["start"].get<double>(), c["rss_mib"]["layouts"].get<double>(),
                c["rss_mib"]["scenes"].get<double>(), c["rss_mib"]["vector_env"].get<double>(),
                c["env_steps_per_s"].get<double>(), c["episodes"].get<long>());
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  bool json = false;
  int i = 1;
  if (i < argc && !std::strcmp(argv[i], "--json")) json = true, ++i;
  if (i >= argc) return Usage();
  const std::string mode = argv[i++];
  std::vector<std::pair<std::string, std::string>> policies;
  int layouts = mode == "cost" ? static_cast<int>(layout::kProcTrainCount) : 50, episodes = 20, peds = 3, envs = 8,
      steps = 2000;
  uint64_t first = layout::kProcTestFirst, seed = 1;
  for (; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    const char* v = a.rfind("--", 0) == 0 && a != "--json" ? next() : nullptr;
    if (a == "--json") json = true;
    else if (!v) return Usage();
    else if (a == "--policy") {
      const std::string s = v;
      const size_t eq = s.find('=');
      policies.push_back(eq == std::string::npos ? std::make_pair(s, s) : std::make_pair(s.substr(0, eq), s.substr(eq + 1)));
    } else if (a == "--layouts") layouts = std::atoi(v);
    else if (a == "--first") first = std::strtoull(v, nullptr, 10);
    else if (a == "--episodes") episodes = std::atoi(v);
    else if (a == "--pedestrians") peds = std::atoi(v);
    else if (a == "--seed") seed = std::strtoull(v, nullptr, 10);
    else if (a == "--envs") envs = std::atoi(v);
    else if (a == "--steps") steps = std::atoi(v);
    else return Usage();
  }
  if (layouts < 1 || layouts > 1000 || episodes < 1 || peds < 0 || peds > layout::kProcMaxPedestrians || envs < 1 ||
      steps < 1) {
    return Usage();
  }
  if (mode == "eval") {
    if (policies.empty()) policies = {{"ROS-NAV", "ros-nav"}};
    return Eval(json, policies, layouts, first, episodes, peds, seed);
  }
  if (mode == "cost") return Cost(json, layouts, envs, steps);
  return Usage();
}
