// Experiment specs: validation in full (every bad field named) and expansion into jobs.
//
// An experiment spec (docs/api.md, "Experiment spec") names policies to train or baselines to run and the
// evaluation grid. Validation collects every error it finds, each with the JSON path of the field, so that a
// client can fix a spec in one round trip. Expansion is a pure function of a valid spec: a training job per
// (policy, seed), an evaluation job per (trained policy seed or baseline, layout, pedestrian count) depending
// on its training job; byte-identical training (or evaluation) work within one experiment becomes one job
// shared by the policies that asked for it.
#pragma once

#include <functional>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.h"

namespace socnav::server {

using Json = nlohmann::json;

struct FieldError {
  std::string field;    // JSON path in the submitted document, e.g. "policies[0].train.seeds[2]"
  std::string message;  // what is wrong with it
};

// What the daemon knows about layouts, for validation. Names only: layouts are never paths.
struct LayoutCatalog {
  std::map<std::string, int> max_pedestrians;        // name -> most pedestrians the layout supports
  std::map<std::string, std::vector<std::string>> training_sets;  // "T1" -> {"WALLS-A", ...}
  // Exported policies a spec may evaluate by name ("model": "t1"): the folders of the daemon's models folder
  // that hold a policy.json (served at /v1/models/NAME/policy.json).
  std::set<std::string> models;
  // Installed layouts, and every procedural one ("PROC-<seed>", generated where it is used).
  bool Has(const std::string& name) const;
  // The most pedestrians `name` supports (64 when unknown).
  int MaxPedestrians(const std::string& name) const;
};

// Limits of one experiment, so that one submit cannot flood the queue.
struct SpecLimits {
  int max_policies = 64;
  int max_seeds = 64;
  int max_jobs = 5000;
  long max_env_steps = 100'000'000;
  int max_episodes = 100'000;
  int max_runs = 100;
  // Memory one job may need (replay buffer and networks, estimated by EstimateTrainMemory); 0: unchecked.
  double max_job_memory_bytes = 0;
  // Bytes a job's checkpoint may reach (the daemon's artifact upload limit); 0: unchecked.
  double max_checkpoint_bytes = 0;
};

// Bytes a training job preallocates: its replay buffer (capacity x (2 observations + action + reward and
// done) floats; an observation is 128 lidar ranges and 16 goal and waypoint values) and its five networks
// (actor, two critics, two targets) with gradients and Adam moments. An estimate from above, for submit-time
// limits: `train` is a policy's train section (sac, num_envs), unchecked values fall back to defaults.
double EstimateTrainMemory(const Json& train);

// Bytes of a training's largest checkpoint: its replay buffer filled to min(buffer_size, env_steps)
// transitions, and the networks as EstimateTrainMemory counts them (an estimate from above).
double EstimateCheckpointBytes(const Json& train);

// Adds to every policy of `spec` that evaluates an exported model ("model": NAME) what that model's
// MODELS_DIR/NAME/policy.json says it was trained on: "model_info": {"layouts", "profile", "env_steps",
// "seed"}. Called on an accepted spec before it is stored; a model file without info adds nothing.
void AnnotateModels(const std::string& models_dir, Json* spec);

struct ExpandedJob {
  std::string kind;                   // "train" | "eval"
  std::vector<std::string> policies;  // experiment policy names served by this job (>= 1)
  std::optional<long> seed;           // training seed (eval jobs: of the train job they evaluate)
  std::optional<std::string> layout;  // eval jobs: the cell
  std::optional<int> pedestrians;     // eval jobs: the cell
  Json spec;                          // the job spec the worker runs (docs/jobs.md)
  std::vector<int> depends_on;        // indices into Expansion::jobs (always earlier ones)
  // JSON pointer into `spec` -> {"job": index into Expansion::jobs, "artifact": name}: the worker downloads
  // the artifact and writes its local path at the pointer before running (e.g. "/policy/path").
  Json inputs = Json::object();
  double weight = 1.0;                // relative cost, for the experiment's progress and ETA
  std::string origin;                 // path in the experiment spec it came from, for job-level errors
  std::string policy_origin;          // eval jobs: where the policy came from ("policies[1].baseline")
};

struct Expansion {
  std::vector<ExpandedJob> jobs;
};

// Checks everything the daemon can check itself. An empty vector means valid.
std::vector<FieldError> ValidateExperiment(const Json& spec, const LayoutCatalog& layouts,
                                           const SpecLimits& limits = {});

// Expands a spec that ValidateExperiment accepted.
Expansion Expand(const Json& spec, const LayoutCatalog& layouts);

// Checks the expanded job specs with a job validator (the worker's, which knows the SAC and environment
// options the daemon passes through). One train job per policy and one eval job per policy are enough: the
// others differ only in values the daemon has validated. A message "sac.batch_size: ..." of a job that came
// from "policies[0].train" is reported as field "policies[0].train.sac.batch_size".
std::vector<FieldError> ValidateJobs(const Expansion& expansion,
                                     const std::function<Status(const Json& job_spec)>& validate);

// Nesting depth of a JSON text (brackets outside strings), counted without parsing it. A body nested deeper
// than kMaxJsonDepth is refused before nlohmann::json (whose parser and serialiser recurse) sees it.
constexpr int kMaxJsonDepth = 64;
int JsonNestingDepth(const std::string& text);

// A stable hash of a request body, for Idempotency-Key comparison (hex).
std::string BodyHash(const std::string& body);

}  // namespace socnav::server
