#include "core/rl/train_job.h"

#include <filesystem>
#include <fstream>

#include "core/env/env.h"
#include "core/layout/layout.h"
#include "core/rl/blas_kernels.h"
#include "core/rl/train_config.h"
#include "core/rl/trainer.h"

namespace socnav::rl {

Status ValidateTrainJob(const nlohmann::json& spec) {
  auto config = TrainConfig::FromJson(spec);
  if (!config.ok()) return config.status();
  auto env_config = env::EnvConfig::FromJson(config->env);
  if (!env_config.ok()) return env_config.status().Context("env");
  if (Status s = env_config->Validate(); !s.ok()) return s.Context("env");
  for (size_t i = 0; i < config->layouts.size(); ++i) {
    std::vector<std::string> set = layout::TrainingSet(config->layouts[i]);
    if (set.empty()) set = {config->layouts[i]};
    for (const std::string& name : set) {
      auto lay = layout::LoadNamed(name);
      if (!lay.ok()) return lay.status().Context("layouts[" + std::to_string(i) + "]");
      // Under pedestrians_fit "layout" a layout draws up to its own maximum, which must still admit the least.
      const bool per_layout = config->pedestrians_fit == "layout";
      const int needed = per_layout ? config->pedestrians_min : config->pedestrians_max;
      if (needed > (*lay)->max_pedestrians) {
        return Status::Error("pedestrians: " + std::to_string(needed) + " exceeds " + name + "'s maximum of " +
                             std::to_string((*lay)->max_pedestrians) +
                             (per_layout ? " (pedestrians_fit \"layout\" needs every layout to allow the minimum)"
                                         : " (pedestrians_fit \"layout\" lets each layout draw up to its own)"));
      }
    }
  }
  return Status::Ok();
}

Status RunTrainJob(const nlohmann::json& spec, JobSink& sink) {
  if (Status s = ValidateTrainJob(spec); !s.ok()) return s;
  auto config = TrainConfig::FromJson(spec);
  auto trainer = Trainer::Create(*config, &sink);
  if (!trainer.ok()) return trainer.status();
  Trainer& t = **trainer;
  const std::string work = sink.WorkDir();
  std::error_code ec;
  std::filesystem::create_directories(work, ec);
  const std::string checkpoint = t.CheckpointPath();
  if (std::filesystem::exists(checkpoint)) {
    if (Status s = t.LoadCheckpoint(checkpoint); !s.ok()) return s;
  }
  const std::string blas = BlasCore();
  sink.Log("training " + config->name + ": " + std::to_string(config->env_steps) + " env steps, " +
           std::to_string(config->num_envs) + " envs, from step " + std::to_string(t.env_steps()) +
           (blas.empty() ? "" : ", BLAS kernels " + blas));
  Status run = t.Run();
  if (!run.ok()) return run;
  if (Status s = t.SaveCheckpoint(checkpoint); !s.ok()) return s;
  if (Status s = t.Export(work); !s.ok()) return s;
  for (const char* name : {"policy.json", "policy.pt", "policy_weights.pt", "checkpoint"}) {
    if (Status s = sink.Artifact(name, work + "/" + name); !s.ok()) return s.Context(std::string("artifact ") + name);
  }
  nlohmann::json perf = t.PerfSummary();
  sink.Log("done: " + perf.dump());
  const std::string perf_path = work + "/perf.json";
  {
    std::ofstream os(perf_path);
    os << perf.dump(2) << "\n";
  }
  sink.Artifact("perf.json", perf_path);
  sink.Progress(1.0, "done");
  return Status::Ok();
}

}  // namespace socnav::rl
