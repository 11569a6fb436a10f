#include "core/eval/eval_job.h"

#include <chrono>
#include <filesystem>
#include <fstream>

#include "core/base/json_util.h"
#include "core/base/rng.h"
#include "core/env/nav_env.h"
#include "core/eval/episode_seeds.h"
#include "core/eval/policy.h"
#include "core/eval/stats.h"
#include "core/layout/layout.h"

namespace socnav::eval {
namespace {

struct Cell {
  std::string layout;
  int pedestrians = -1;  // -1: the layout's default
};

struct EvalSpec {
  std::string name = "eval";
  uint64_t seed = 1;
  nlohmann::json policy;
  std::vector<Cell> cells;
  int runs = 3;
  int episodes = 100;
  int record = 0;
  nlohmann::json env = nlohmann::json::object();
};

Result<EvalSpec> ParseSpec(const nlohmann::json& spec) {
  using namespace json_util;
  EvalSpec e;
  if (Status s = CheckKeys(spec, "", {"kind", "name", "seed", "policy", "cells", "runs", "episodes", "record", "env"});
      !s.ok())
    return s;
  std::string kind = "eval";
  if (Status s = ReadString(spec, "kind", "", &kind, false); !s.ok()) return s;
  if (kind != "eval") return Status::Error("kind: expected \"eval\", got \"" + kind + "\"");
  if (Status s = ReadString(spec, "name", "", &e.name, false); !s.ok()) return s;
  if (spec.contains("seed")) {
    if (!spec["seed"].is_number_unsigned() && !(spec["seed"].is_number_integer() && spec["seed"].get<long long>() >= 0))
      return Status::Error("seed: expected a non-negative integer");
    e.seed = spec["seed"].get<uint64_t>();
  }
  if (!spec.contains("policy")) return Status::Error("policy: required");
  e.policy = spec["policy"];
  if (!spec.contains("cells") || !spec["cells"].is_array() || spec["cells"].empty()) {
    return Status::Error("cells: expected a non-empty array of {\"layout\", \"pedestrians\"}");
  }
  for (size_t i = 0; i < spec["cells"].size(); ++i) {
    const auto& c = spec["cells"][i];
    const std::string path = Join("cells", i);
    if (Status s = CheckKeys(c, path, {"layout", "pedestrians"}); !s.ok()) return s;
    Cell cell;
    if (Status s = ReadString(c, "layout", path, &cell.layout, true); !s.ok()) return s;
    long peds = -1;
    if (Status s = ReadInt(c, "pedestrians", path, -1, 64, &peds, false); !s.ok()) return s;
    cell.pedestrians = static_cast<int>(peds);
    e.cells.push_back(cell);
  }
  long v = e.runs;
  if (Status s = ReadInt(spec, "runs", "", 1, 1000, &v, false); !s.ok()) return s;
  e.runs = static_cast<int>(v);
  v = e.episodes;
  if (Status s = ReadInt(spec, "episodes", "", 1, 1000000, &v, false); !s.ok()) return s;
  e.episodes = static_cast<int>(v);
  v = e.record;
  if (Status s = ReadInt(spec, "record", "", 0, 1000000, &v, false); !s.ok()) return s;
  e.record = static_cast<int>(v);
  if (spec.contains("env")) {
    if (!spec["env"].is_object()) return Status::Error("env: expected an object");
    e.env = spec["env"];
  }
  return e;
}

Status CheckCells(const EvalSpec& e, const env::EnvConfig& config,
                  std::vector<std::shared_ptr<const layout::Layout>>* layouts) {
  for (size_t i = 0; i < e.cells.size(); ++i) {
    auto lay = layout::LoadNamed(e.cells[i].layout);
    if (!lay.ok()) return lay.status().Context("cells[" + std::to_string(i) + "].layout");
    if (e.cells[i].pedestrians > (*lay)->max_pedestrians) {
      return Status::Error("cells[" + std::to_string(i) + "].pedestrians: " + std::to_string(e.cells[i].pedestrians) +
                           " exceeds " + e.cells[i].layout + "'s maximum of " +
                           std::to_string((*lay)->max_pedestrians));
    }
    if (layouts) layouts->push_back(*lay);
  }
  return Status::Ok();
}

}  // namespace

Status ValidateEvalJob(const nlohmann::json& spec) {
  auto e = ParseSpec(spec);
  if (!e.ok()) return e.status();
  auto config = env::EnvConfig::FromJson(e->env);
  if (!config.ok()) return config.status().Context("env");
  if (Status s = config->Validate(); !s.ok()) return s.Context("env");
  if (Status s = CheckCells(*e, *config, nullptr); !s.ok()) return s;
  auto policy = MakePolicy(e->policy, "policy");
  return policy.ok() ? Status::Ok() : policy.status();
}

Status ResetProtocolEpisode(env::NavEnv& env, uint64_t episode_seed, int pedestrians, uint64_t* seed, long* redraws) {
  uint64_t s = episode_seed;
  Status setup = env.Reset(s, pedestrians);
  for (int attempt = 1; !setup.ok() && attempt < env::kEpisodeSetupDraws; ++attempt) {
    if (redraws) ++*redraws;
    s = RedrawSeed(episode_seed, attempt);
    setup = env.Reset(s, pedestrians);
  }
  if (seed) *seed = s;
  return setup.ok() ? setup : setup.Context("no episode in " + std::to_string(env::kEpisodeSetupDraws) + " draws");
}

Result<nlohmann::json> RunEvalJob(const nlohmann::json& spec, JobSink& sink) {
  auto parsed = ParseSpec(spec);
  if (!parsed.ok()) return parsed.status();
  const EvalSpec& e = *parsed;
  auto config = env::EnvConfig::FromJson(e.env);
  if (!config.ok()) return config.status().Context("env");
  if (Status s = config->Validate(); !s.ok()) return s.Context("env");
  std::vector<std::shared_ptr<const layout::Layout>> layouts;
  if (Status s = CheckCells(e, *config, &layouts); !s.ok()) return s;
  auto policy = MakePolicy(e.policy, "policy");
  if (!policy.ok()) return policy.status();
  Policy& pi = **policy;

  const std::string work = sink.WorkDir();
  std::error_code ec;
  std::filesystem::create_directories(work + "/episodes", ec);
  std::ofstream episodes_csv(work + "/episodes.csv");
  episodes_csv << "layout,pedestrians,run,episode,seed,outcome,steps,path_length,time,pso_cm,return\n";

  const long total = static_cast<long>(e.cells.size()) * e.runs * e.episodes;
  long done = 0;
  const auto start = std::chrono::steady_clock::now();
  nlohmann::json rows = nlohmann::json::array();
  env::EnvConfig record_config = *config;
  record_config.record = true;
  for (size_t c = 0; c < e.cells.size(); ++c) {
    const Cell& cell = e.cells[c];
    auto scene = env::BuildScene(layouts[c], *config);
    if (!scene.ok()) return scene.status().Context("cells[" + std::to_string(c) + "]");
    env::NavEnv plain(*scene, *config), recording(*scene, record_config);
    const int peds = cell.pedestrians >= 0 ? cell.pedestrians : layouts[c]->default_pedestrians;
    std::vector<RunCounts> runs;
    long redrawn = 0;
    nlohmann::json recorded = nlohmann::json::array();
    for (int r = 0; r < e.runs; ++r) {
      RunCounts counts;
      counts.run = r;
      for (int k = 0; k < e.episodes; ++k) {
        if (sink.StopRequested()) return Status::Error("stopped after " + std::to_string(done) + " episodes");
        const bool record = r == 0 && k < e.record;
        env::NavEnv& env = record ? recording : plain;
        uint64_t seed = 0;
        if (Status s = ResetProtocolEpisode(env, EpisodeSeed(e.seed, cell.layout, peds, r, k), peds, &seed, &redrawn);
            !s.ok()) {
          return s.Context("cells[" + std::to_string(c) + "] run " + std::to_string(r) + " episode " +
                           std::to_string(k));
        }
        pi.BeginEpisode(env);
        while (!env.Done()) env.Step(pi.Act(env));
        pi.EndEpisode(env);
        const env::EpisodeMetrics& m = env.Metrics();
        ++counts.episodes;
        switch (m.outcome) {
          case env::Outcome::kSuccess:
            ++counts.success;
            counts.path_length_sum += m.path_length;
            counts.time_to_goal_sum += m.time;
            break;
          case env::Outcome::kPedestrianCollision: ++counts.pedestrian_collision; break;
          case env::Outcome::kObstacleCollision: ++counts.obstacle_collision; break;
          default: ++counts.timeout; break;  // time limit, or an episode truncated by numerical trouble
        }
        counts.pso_sum += m.pso_cm;
        counts.pso_sumsq += m.pso_cm * m.pso_cm;
        episodes_csv << cell.layout << ',' << peds << ',' << r << ',' << k << ',' << seed << ','
                     << env::OutcomeName(m.outcome) << ',' << m.steps << ',' << m.path_length << ',' << m.time << ','
                     << m.pso_cm << ',' << m.episode_return << '\n';
        if (record) {
          const std::string name = "episodes/" + cell.layout + "-" + std::to_string(peds) + "-r" + std::to_string(r) +
                                   "-e" + std::to_string(k) + ".json";
          const std::string path = work + "/" + name;
          {
            std::ofstream os(path);
            os << env.Recording().dump();
          }
          if (Status s = sink.Artifact(name, path); !s.ok()) sink.Log("artifact " + name + ": " + s.message());
          recorded.push_back(name);
        }
        ++done;
        if (done % 10 == 0 || done == total) {
          const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
          char line[200];
          std::snprintf(line, sizeof(line), "%s/%d r%d: episode %ld/%ld, %.1f episodes/s", cell.layout.c_str(), peds, r,
                        done, total, elapsed > 0 ? done / elapsed : 0.0);
          sink.Progress(static_cast<double>(done) / total, line);
        }
      }
      runs.push_back(counts);
    }
    nlohmann::json runs_json = nlohmann::json::array();
    for (const RunCounts& rc : runs) runs_json.push_back(rc.ToJson());
    rows.push_back({{"layout", cell.layout},
                    {"pedestrians", peds},
                    {"runs", runs_json},
                    {"summary", Summarize(runs).ToJson()},
                    {"redrawn", redrawn},
                    {"recorded", recorded}});
  }
  episodes_csv.close();
  nlohmann::json result = {{"policy", e.name}, {"policy_spec", e.policy}, {"seed", e.seed}, {"rows", rows}};
  const std::string path = work + "/result.json";
  {
    std::ofstream os(path);
    os << result.dump(2) << "\n";
  }
  if (Status s = sink.Artifact("result.json", path); !s.ok()) sink.Log("artifact result.json: " + s.message());
  if (Status s = sink.Artifact("episodes.csv", work + "/episodes.csv"); !s.ok()) sink.Log(s.message());
  sink.Progress(1.0, "done");
  return result;
}

}  // namespace socnav::eval
