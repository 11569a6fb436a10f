// SacAgent: Soft Actor-Critic (Haarnoja et al. 2018, with automatic entropy tuning) for the 2-D action
// (v, w). Torch-free header (pimpl): only sac.cc sees torch.
//
// Networks (each with its own lidar head; none shared, so no gradient of one loss moves another's features):
//   features(o) = o ("mlp"), [o, exp(-lidar(o) * lidar_range / lidar_near)] ("mlp" with lidar_near > 0), or
//          [o without the lidar, conv(lidar(o))] ("conv"), of the actor's part o of a row;
//   a critic's features are [features(o), c] with c the row's critic state (NetSpec::critic_state, empty
//          unless sac.critic_pedestrians > 0);
//   actor  pi(a|o): features(o) -> hidden x hidden_layers (ReLU) -> mean, log_std (2 each);
//          log_std = min + (max - min) (tanh(raw) + 1) / 2; a = tanh(mean + std * eps), eps ~ N(0, I);
//   critics Q1, Q2(o, a): [features(o), c, a] -> critic width x hidden_layers (ReLU) -> 1 (the width is
//          sac.critic_hidden, or hidden when that is 0); target copies by Polyak;
//          with sac.critic_norm "layer" each hidden layer is Linear -> LayerNorm (no scale or shift) -> ReLU.
// Actions live in the normalised box [-1, 1]^2 everywhere inside (buffer, critics, entropy); the env gets
// low + (a + 1) / 2 (high - low) (ToEnvAction).
//
// One update, in this order (CleanRL / SB3 form):
//   y       = r + gamma (1 - terminated) (min_j Qtarg_j(o', a') - alpha log pi(a'|o')),  a' ~ pi(.|o')
//             (with sac.n_step > 1 the buffer's r, o' and terminated make gamma (1 - terminated) = gamma^k:
//             replay_buffer.h)
//   L_Q     = mean (Q1(o, a) - y)^2 + mean (Q2(o, a) - y)^2                 -> Adam step on Q1, Q2
//   L_pi    = mean (alpha log pi(a~|o) - min_j Q_j(o, a~)),  a~ ~ pi(.|o)   -> Adam step on the actor
//   L_alpha = -mean (log_alpha (log pi(a~|o) + target_entropy))             -> Adam step on log_alpha
//   Qtarg  <- tau Q + (1 - tau) Qtarg
// log pi(a|o) = sum_i [N(u_i; mean_i, std_i) - log(1 - tanh(u_i)^2)] with the stable form
// log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u)). Every random number comes from the caller's Rng
// (acting and the updates' eps), so with one torch thread the whole run is a function of the seed.
//
// Not thread-safe. torch::set_num_threads is the caller's business (it is global).
#pragma once

#include <array>
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/rng.h"
#include "core/base/status.h"
#include "core/rl/replay_buffer.h"
#include "core/rl/train_config.h"

namespace socnav::rl {

inline constexpr int kActDim = 2;

// The observation's shape as the networks see it.
struct NetSpec {
  int obs_dim = 0;                         // > 0
  int lidar_offset = 0;                    // the lidar slice [offset, offset + beams) of the observation
  int lidar_beams = 0;                     // > 0 for the conv head and lidar_near
  double lidar_range = 10.0;               // m: the range an observation's lidar value 1 stands for
  int lidar_history = 0;                   // previous lidar frames at the end of the observation (exported)
  // Floats at the end of every row that only the critics read (sac.critic_pedestrians); the actor reads
  // the first actor_dim() and is exported with that width.
  int critic_state = 0;
  int actor_dim() const { return obs_dim - critic_state; }
  std::array<double, kActDim> action_low = {-1, -1};   // env units
  std::array<double, kActDim> action_high = {1, 1};
};

struct UpdateStats {
  double critic_loss = 0, actor_loss = 0, alpha_loss = 0;
  double alpha = 0;     // after the update
  double q_mean = 0;    // mean Q1(o, a) over the batch
  double entropy = 0;   // -mean log pi(a~|o)
};

struct Losses {
  double critic = 0, actor = 0, alpha = 0;
};

class SacAgent {
 public:
  // Builds the networks with weights drawn from `init_seed` (torch's generator, reseeded here).
  SacAgent(const SacConfig& config, const NetSpec& spec, uint64_t init_seed);
  ~SacAgent();
  SacAgent(const SacAgent&) = delete;
  SacAgent& operator=(const SacAgent&) = delete;

  const NetSpec& spec() const;
  // n rows (n x obs_dim, row-major; the actor reads the first actor_dim of each) -> n normalised actions
  // (n x 2) in [-1, 1].
  void ActStochastic(const float* obs, int n, Rng& rng, float* actions);
  void ActDeterministic(const float* obs, int n, float* actions);
  std::array<double, kActDim> ToEnvAction(const float* normalised) const;

  // One gradient update (all four steps above) on `batch`; eps drawn from rng.
  UpdateStats Update(const Batch& batch, Rng& rng);
  long updates() const;
  double alpha() const;

  // Threads an update may use beside torch's intra-op ones: 2 runs the fused engine's two critics side by
  // side (bit-identical to 1); the torch engine ignores it. Returns the lanes in effect.
  int SetLanes(int lanes);

  // The three losses at the current parameters for given eps (batch x 2 each, row-major): eps_next for a',
  // eps_pi for a~. For tests of the loss math.
  Losses ComputeLosses(const Batch& batch, const std::vector<float>& eps_next, const std::vector<float>& eps_pi);

  // Parameters of one network in registration order (weights row-major): "actor", "q1", "q2", "q1_target",
  // "q2_target"; "log_alpha" gives one value. For tests and resume checks.
  std::vector<std::vector<float>> Parameters(const std::string& network) const;
  void SetParameters(const std::string& network, const std::vector<std::vector<float>>& values);

  // Whole learner state (networks, targets, optimisers, log_alpha, update count) as bytes.
  Status Save(std::ostream& os) const;
  Status Load(std::istream& is);

  // The actor for deployment: policy.json for core/eval's MlpActor (format in core/eval/mlp_actor.h),
  // a TorchScript module (forward(obs: [n, obs_dim]) -> deterministic env actions [n, 2]) loadable with
  // torch::jit::load / torch.jit.load, and the actor module's weights by torch::save.
  nlohmann::json ExportPolicyJson(const nlohmann::json& info) const;
  Status ExportTorchScript(const std::string& path) const;
  Status SaveActorWeights(const std::string& path) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Runs a TorchScript actor file on one observation, for checks (returns the env action).
Result<std::array<double, kActDim>> RunTorchScriptActor(const std::string& path, const std::vector<float>& obs);

// Sets torch's intra-op thread count (global to the process).
void SetTorchThreads(int threads);

}  // namespace socnav::rl
