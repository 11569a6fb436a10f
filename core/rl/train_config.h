// The training job's configuration, read from a train spec (docs/jobs.md). Torch-free.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.h"

namespace socnav::rl {

// Soft Actor-Critic hyper-parameters. Paper values where the paper gives them (Adam, gamma, learning rates,
// buffer); the rest are our documented choices: the configuration of the T1 benchmark that meets its bar on
// 2 cores (bench/results/t1_run8_*, courteous pedestrians).
struct SacConfig {
  int batch_size = 128;             // transitions per gradient update, [1, 65536]
  int hidden = 128;                 // width of every hidden layer of the actor (and of the critics), [1, 4096]
  // Width of the critics' hidden layers, [0, 4096]; 0 = hidden (one width for all five networks, the paper's
  // MLPs). The actor, and so the exported policy, is `hidden` wide either way; wider critics cost update time
  // roughly in proportion to their parameters (core/rl/README.md).
  int critic_hidden = 0;
  int hidden_layers = 2;            // hidden layers after the features, [1, 8]
  // Lidar featurising head (each network has its own): "mlp" (the 128 ranges go with goal and waypoints
  // straight into the MLP) or "conv" (two 1D convolutions over the ranges, then a linear layer to
  // conv_features, joined with goal and waypoints). core/rl/README.md has the measurements behind the default.
  std::string lidar_head = "mlp";
  int conv_channels = 16;           // channels of both 1D convolutions, [1, 256]
  int conv_features = 64;           // output of the lidar head's linear layer, [1, 1024]
  // m, [0, 10]; 0 = off (a spec with the conv head defaults to 0). With the "mlp" head, each range r also
  // enters as exp(-r / lidar_near): features that resolve the last half metre (0.04 m and 0.3 m from a door
  // jamb are 0.004 and 0.03 apart as r / 10 m, 0.37 apart as exp(-r / 0.5 m)) and fade beyond two metres.
  // Measured in the T1 benchmark: core/rl/README.md. With the "conv" head they are the first convolution's
  // second input channel (the ranges the first).
  double lidar_near = 0.5;
  // Previous lidar frames appended to every observation the networks see, [0, 8] (core/env/lidar_history.h):
  // 0 = the paper's observation; 1 = also the ranges of 0.25 s before, which show which way pedestrians
  // move. Measured on the paper's task: core/rl/README.md.
  int lidar_history = 0;
  double gamma = 0.99;              // discount, [0, 1)
  // Steps of reward in each critic target, [1, 10]: y = r_t + ... + gamma^(n-1) r_(t+n-1) + gamma^n (1 - done)
  // V(o_(t+n)), fewer steps at an episode's end (ReplayBuffer, NStepAccumulator). 1 = the paper's one-step SAC.
  int n_step = 1;
  // Pedestrians the critics see exactly, [0, 16] (an asymmetric actor-critic): every observation row the
  // critics read ends with core/env/critic_state.h's state of the robot's velocity and the nearest
  // critic_pedestrians pedestrians (robot-frame positions and velocities), which the actor never reads; the
  // exported policy is the actor alone and takes the same observation as with 0. 0 = the paper's critics,
  // trained bit for bit as before the key existed.
  int critic_pedestrians = 0;
  // Normalisation in the critics' hidden layers: "none" (the paper's MLP) or "layer" (each hidden layer's
  // pre-activations normalised over the layer to mean 0 and variance 1, without learned scale or shift,
  // before the ReLU; Ba et al. 2016's layer normalisation, which keeps the critics' regression well scaled as
  // their targets move). The actor, and so the exported policy, is the same either way.
  std::string critic_norm = "none";
  // Left-right reflection of replayed transitions, [0, 1]: each transition of every sampled batch is, with this
  // probability, replaced by its mirror image (o and o' reflected in the robot's heading axis,
  // core/env/lidar_history.h MirrorAgentObservation, with the critics' state; the angular velocity's sign
  // flipped; reward and termination kept). The mirror world is as valid as the world (walls, pedestrians and the
  // differential drive have no handedness), so a transition teaches both. 0 = no reflection, trained bit for bit
  // as before the key existed; the exported policy takes the same observation either way.
  double mirror = 0.0;
  double tau = 0.005;               // Polyak factor of the target critics, (0, 1]
  double actor_lr = 3e-4;           // Adam learning rates, (0, 1]
  double critic_lr = 3e-4;
  double alpha_lr = 3e-4;
  double init_alpha = 0.1;          // initial entropy temperature, > 0 (choice: 1.0 wastes many updates)
  double target_entropy = -2.0;     // nats, = -|A|
  double updates_per_step = 1.0;    // gradient updates per environment step (UTD), (0, 16]; 1 = four per
                                    // vector step of 4 environments
  long warmup_steps = 5000;         // environment steps of uniform random actions before learning, >= 0
  long buffer_size = 150000;        // transitions, >= batch_size
  int threads = 1;                  // torch intra-op threads, [1, 64] (1: exact resume; 2 is faster on an
                                    // idle 2-core machine, much slower on a busy one)
  double log_std_min = -5.0;        // actor log standard deviation range (squashed by tanh into it)
  double log_std_max = 1.0;
  // How an update is computed (the same math; not the same rounding, so runs differ between engines):
  // "fused" (hand-written forward and backward on flat parameter buffers: core/rl/sac_fused.h; 2-3x faster
  // at the defaults, measured in bench/results/bench_sac.txt) or "torch" (libtorch autograd and optimisers,
  // the original path). Both run either lidar head. Not part of a checkpoint's identity: both
  // write the same checkpoint format, and either resumes the other's.
  std::string engine = "fused";

  Status Validate() const;
  int CriticWidth() const { return critic_hidden > 0 ? critic_hidden : hidden; }
};

struct TrainConfig {
  std::string name = "train";
  uint64_t seed = 1;
  std::vector<std::string> layouts;     // layout names; an episode draws one by layout_sampling
  // "uniform" (the paper's) or "failures": layouts drawn by their recent failure rate (env::LayoutSampling).
  std::string layout_sampling = "uniform";
  // With "failures": the weight of a layout's latest episode in its failure rate, (0, 1]. Given with
  // "uniform", an error: it would change nothing.
  double layout_sampling_average = 0.02;
  // Failure restarts (env::VectorEnv::SetFailureRestarts): the probability, [0, 1], that an episode ending in a
  // collision is followed by the same episode replayed to restart_back seconds (in (0, 30], rounded to action
  // steps, at least one) before the collision. 0: none, the paper's episodes. restart_back given with 0 is an error.
  double restart_failures = 0.0;
  double restart_back = 2.0;
  int pedestrians_min = -1;             // per training episode; -1 = each layout's default count
  int pedestrians_max = -1;
  // "all": every layout of the set must allow pedestrians_max (the paper's single count). "layout": each
  // episode draws from [pedestrians_min, min(pedestrians_max, its layout's pedestrians.max)], so one range
  // serves layouts of different capacities (every layout must allow pedestrians_min).
  std::string pedestrians_fit = "all";
  long env_steps = 200000;              // environment steps in total (summed over environments)
  int num_envs = 4;                     // [1, 256]
  int env_threads = 1;                  // threads stepping the environments, [1, 64]
  long eval_every = 10000;              // environment steps between interleaved evaluations (0: never)
  int eval_episodes = 20;               // per evaluation, spread over the layouts round-robin, fixed seeds
  int eval_pedestrians = -1;            // in evaluation; -1 = each layout's default count
  long checkpoint_every = 10000;        // environment steps between checkpoints (0: only on stop and at end)
  long log_every = 1000;                // environment steps between metric batches
  SacConfig sac;
  nlohmann::json env = nlohmann::json::object();  // EnvConfig overrides (EnvConfig::FromJson)

  // Parses a train spec. Strict: unknown keys are errors naming the field. Does not load layouts.
  static Result<TrainConfig> FromJson(const nlohmann::json& spec);
  nlohmann::json ToJson() const;
};

}  // namespace socnav::rl
