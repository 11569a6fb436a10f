// ReplayBuffer: a fixed-capacity ring of transitions (o, a, r, o', terminated) for off-policy learning.
//
// Storage is flat float arrays (struct of arrays), so a sampled batch is copied into contiguous rows that the
// learner wraps without conversion. Once full, each Add overwrites the oldest transition. `terminated` is 1
// only for true terminations (success, collision); a time-limit truncation is stored with terminated = 0 and
// o' = the last observation of the episode, so that the learner bootstraps through it. Not thread-safe.
#pragma once

#include <cstdint>
#include <iosfwd>
#include <vector>

#include "core/base/rng.h"
#include "core/base/status.h"

namespace socnav::rl {

struct Batch {
  int size = 0;
  std::vector<float> obs;         // size x obs_dim
  std::vector<float> action;      // size x act_dim
  std::vector<float> reward;      // size
  std::vector<float> next_obs;    // size x obs_dim
  std::vector<float> terminated;  // size, 0 or 1
};

class ReplayBuffer {
 public:
  // capacity > 0, obs_dim > 0, act_dim > 0. Memory: capacity * (2 obs_dim + act_dim + 2) floats.
  ReplayBuffer(long capacity, int obs_dim, int act_dim);

  void Add(const float* obs, const float* action, float reward, const float* next_obs, bool terminated);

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

}  // namespace socnav::rl
