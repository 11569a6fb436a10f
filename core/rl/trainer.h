// Trainer: the SAC collection-and-update loop over a VectorEnv, with interleaved evaluation, metrics,
// checkpoints and export. Torch-free header (the agent is behind SacAgent's pimpl).
//
// Loop, per vector step of num_envs environment steps:
//   1. actions: uniform in the action box during warm-up, then sampled from the actor (stochastic);
//   2. VectorEnv::Step; each slot's transition (o, a, r, o', terminated) goes to the replay buffer, with o' the
//      last observation of the ended episode after an auto-reset, and terminated false on time-limit
//      truncation (bootstrap through it);
//   3. gradient updates: after warm-up, as many as bring the count to floor(updates_per_step * steps since
//      warm-up);
//   4. metrics every log_every steps, an evaluation every eval_every, a checkpoint every checkpoint_every.
// Randomness: one root seed. Weights from DeriveSeed(seed, 1000), actions from DeriveSeed(seed, 1001), batches
// and update noise from DeriveSeed(seed, 1002), the environments from VectorEnv(seed). Evaluation episodes:
// DeriveSeed(seed ^ kEvalSalt, k) for episode k, the same at every evaluation of the run.
//
// Why no collect/learn overlap on two threads: an environment step costs ~0.01-0.1 ms and the batched actor
// forward ~0.05 ms, against 15-27 ms for one update; overlapping would save < 2% and cost bit-exact resume.
// Both cores go to the update instead (sac.threads = 2) when the machine is otherwise idle.
#pragma once

#include <memory>
#include <string>

#include <nlohmann/json.hpp>

#include "core/base/job_sink.h"
#include "core/base/status.h"
#include "core/rl/train_config.h"

namespace socnav::rl {

class Trainer {
 public:
  // Loads the layouts, builds scenes, environments and the learner. Errors name the field of the spec.
  static Result<std::unique_ptr<Trainer>> Create(const TrainConfig& config, JobSink* sink);
  ~Trainer();

  // Trains until config.env_steps (or `stop_at_steps` when >= 0, for tests), checking sink->StopRequested()
  // once per vector step. Returns OK when the target was reached; on a stop request writes the checkpoint to
  // CheckpointPath() and returns an error whose message starts with "stopped".
  Status Run(long stop_at_steps = -1);

  // Checkpoint: a single file written to path + ".tmp" then renamed over path. Holds the config, counters,
  // every generator state, the VectorEnv state, the learner (networks, targets, optimisers, log_alpha) and
  // the replay buffer. Load refuses a checkpoint of a different config (network shape, seed, layouts).
  Status SaveCheckpoint(const std::string& path);
  Status LoadCheckpoint(const std::string& path);
  std::string CheckpointPath() const;  // sink->WorkDir() + "/checkpoint"

  // Writes dir/policy.json, dir/policy.pt (TorchScript) and dir/policy_weights.pt.
  Status Export(const std::string& dir);

  // One interleaved evaluation now: {"success_rate", "return", "collision_rate", "timeout_rate", "episodes"}.
  nlohmann::json Evaluate();

  long env_steps() const;
  long updates() const;
  // The learner's parameters flattened (actor, critics, targets, log_alpha), for resume tests.
  std::vector<float> FlatParameters() const;
  // Figures of the run so far: updates/s, env steps/s, seconds in updates, collection and evaluation.
  nlohmann::json PerfSummary() const;

 private:
  Trainer();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace socnav::rl
