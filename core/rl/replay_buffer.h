// ReplayBuffer: a fixed-capacity ring of transitions (o, a, r, o', terminated) for off-policy learning.
//
// Storage is flat float arrays (struct of arrays), so a sampled batch is copied into contiguous rows that the
// learner wraps without conversion. Once full, each Add overwrites the oldest transition. `terminated` is 1
// only for true terminations (success, collision); a time-limit truncation is stored with terminated = 0 and
// o' = the last observation of the episode, so that the learner bootstraps through it. An n-step transition
// (NStepAccumulator) over k steps stores r = the discounted sum of its k rewards, o' = the observation k steps
// on and terminated = 1 - gamma^(k-1) (1 - done), so that the learner's bootstrap factor gamma (1 - terminated)
// is gamma^k (1 - done); k = 1 stores the one-step transition unchanged. Not thread-safe.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/rng.h"
#include "core/base/status.h"

namespace socnav::rl {

struct Batch {
  int size = 0;
  std::vector<float> obs;         // size x obs_dim
  std::vector<float> action;      // size x act_dim
  std::vector<float> reward;      // size
  std::vector<float> next_obs;    // size x obs_dim
  std::vector<float> terminated;  // size: 0 or 1, or 1 - gamma^(k-1) for an n-step transition over k steps
};

class ReplayBuffer {
 public:
  // capacity > 0, obs_dim > 0, act_dim > 0. Memory: capacity * (2 obs_dim + act_dim + 2) floats.
  ReplayBuffer(long capacity, int obs_dim, int act_dim);

  void Add(const float* obs, const float* action, float reward, const float* next_obs, bool terminated);
  // A transition over `steps` >= 1 environment steps: `reward` their discounted sum, `next_obs` the
  // observation after the last, `terminated` whether that last one ended the episode by a true termination.
  void Add(const float* obs, const float* action, float reward, const float* next_obs, bool terminated, int steps,
           double gamma);

  long size() const { return size_; }
  long capacity() const { return capacity_; }
  int obs_dim() const { return obs_dim_; }
  int act_dim() const { return act_dim_; }
  // Total transitions ever added (size() saturates at capacity()).
  long added() const { return added_; }

  // Fills `out` with `batch_size` transitions drawn uniformly with replacement (requires size() > 0).
  // Uses exactly batch_size draws of rng.Index(size()), so a resumed run draws the same batches.
  void Sample(int batch_size, Rng& rng, Batch* out) const;
  // The transition at ring slot i in [0, size()), oldest first when i counts from OldestSlot().
  long OldestSlot() const { return size_ < capacity_ ? 0 : next_; }
  void Get(long slot, Batch* out) const;  // a batch of one

  // Binary form (only the filled part), for checkpoints. Load requires the same capacity and dimensions.
  Status Save(std::ostream& os) const;
  Status Load(std::istream& is);

 private:
  void CopyRow(long slot, int row, Batch* out) const;

  long capacity_;
  int obs_dim_, act_dim_;
  long next_ = 0;   // slot the next Add writes
  long size_ = 0;
  long added_ = 0;
  std::vector<float> obs_, action_, reward_, next_obs_, terminated_;
};

// Turns one environment's stream of one-step transitions into n-step ones (n >= 1): each transition enters
// the buffer once the n steps after it are known, with their rewards discounted and summed and the observation
// n steps on; at an episode's end every pending one enters with the steps it has (fewer than n), bootstrapping
// from the episode's last observation unless the episode terminated. n = 1 adds each transition as it comes.
class NStepAccumulator {
 public:
  NStepAccumulator(int n, double gamma, int obs_dim, int act_dim);

  // One step of the environment: (obs, action) led to `reward` and `next_obs`; `episode_end` when the episode
  // ended there (`terminated` when by a true termination, not by the time limit).
  void Push(const float* obs, const float* action, float reward, const float* next_obs, bool terminated,
            bool episode_end, ReplayBuffer* buffer);
  size_t pending() const { return static_cast<size_t>(count_); }

  // The pending steps, for checkpoints: a list of {obs, action, reward}; LoadState requires the same dims.
  nlohmann::json SaveState() const;
  Status LoadState(const nlohmann::json& state);

 private:
  void Emit(const float* next_obs, bool terminated, ReplayBuffer* buffer);  // the oldest pending step
  float* ObsAt(int k) { return &obs_[static_cast<size_t>((head_ + k) % n_) * obs_dim_]; }
  float* ActionAt(int k) { return &action_[static_cast<size_t>((head_ + k) % n_) * act_dim_]; }

  int n_;
  double gamma_;
  int obs_dim_, act_dim_;
  // The pending steps, a ring of n slots allocated once: slot (head_ + k) % n holds the k-th oldest.
  std::vector<float> obs_, action_, reward_;
  int head_ = 0, count_ = 0;
};

}  // namespace socnav::rl
