#include "core/rl/replay_buffer.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <istream>
#include <ostream>

namespace socnav::rl {
namespace {

constexpr uint64_t kMagic = 0x31667562766e6373ULL;  // "scnvbuf1"

template <typename T>
void WritePod(std::ostream& os, const T& v) { os.write(reinterpret_cast<const char*>(&v), sizeof(T)); }
template <typename T>
bool ReadPod(std::istream& is, T* v) { return static_cast<bool>(is.read(reinterpret_cast<char*>(v), sizeof(T))); }

void WriteFloats(std::ostream& os, const std::vector<float>& v, size_t count) {
  os.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(count * sizeof(float)));
}
bool ReadFloats(std::istream& is, std::vector<float>* v, size_t count) {
  return static_cast<bool>(is.read(reinterpret_cast<char*>(v->data()), static_cast<std::streamsize>(count * sizeof(float))));
}

}  // namespace

ReplayBuffer::ReplayBuffer(long capacity, int obs_dim, int act_dim)
    : capacity_(capacity), obs_dim_(obs_dim), act_dim_(act_dim) {
  assert(capacity > 0 && obs_dim > 0 && act_dim > 0);
  obs_.resize(static_cast<size_t>(capacity) * obs_dim);
  next_obs_.resize(static_cast<size_t>(capacity) * obs_dim);
  action_.resize(static_cast<size_t>(capacity) * act_dim);
  reward_.resize(capacity);
  terminated_.resize(capacity);
}

void ReplayBuffer::Add(const float* obs, const float* action, float reward, const float* next_obs,
                       bool terminated) {
  const size_t i = static_cast<size_t>(next_);
  std::memcpy(&obs_[i * obs_dim_], obs, sizeof(float) * obs_dim_);
  std::memcpy(&next_obs_[i * obs_dim_], next_obs, sizeof(float) * obs_dim_);
  std::memcpy(&action_[i * act_dim_], action, sizeof(float) * act_dim_);
  reward_[i] = reward;
  terminated_[i] = terminated ? 1.0f : 0.0f;
  next_ = (next_ + 1) % capacity_;
  if (size_ < capacity_) ++size_;
  ++added_;
}

void ReplayBuffer::Add(const float* obs, const float* action, float reward, const float* next_obs, bool terminated,
                       int steps, double gamma) {
  assert(steps >= 1);
  if (steps == 1) {
    Add(obs, action, reward, next_obs, terminated);
    return;
  }
  Add(obs, action, reward, next_obs, false);
  const long slot = (next_ + capacity_ - 1) % capacity_;
  terminated_[static_cast<size_t>(slot)] = terminated ? 1.0f : static_cast<float>(1.0 - std::pow(gamma, steps - 1));
}

void ReplayBuffer::CopyRow(long slot, int row, Batch* out) const {
  const size_t s = static_cast<size_t>(slot), r = static_cast<size_t>(row);
  std::memcpy(&out->obs[r * obs_dim_], &obs_[s * obs_dim_], sizeof(float) * obs_dim_);
  std::memcpy(&out->next_obs[r * obs_dim_], &next_obs_[s * obs_dim_], sizeof(float) * obs_dim_);
  std::memcpy(&out->action[r * act_dim_], &action_[s * act_dim_], sizeof(float) * act_dim_);
  out->reward[r] = reward_[s];
  out->terminated[r] = terminated_[s];
}

static void Resize(Batch* out, int n, int obs_dim, int act_dim) {
  out->size = n;
  out->obs.resize(static_cast<size_t>(n) * obs_dim);
  out->next_obs.resize(static_cast<size_t>(n) * obs_dim);
  out->action.resize(static_cast<size_t>(n) * act_dim);
  out->reward.resize(n);
  out->terminated.resize(n);
}

void ReplayBuffer::Sample(int batch_size, Rng& rng, Batch* out) const {
  assert(size_ > 0 && batch_size > 0);
  Resize(out, batch_size, obs_dim_, act_dim_);
  for (int b = 0; b < batch_size; ++b) CopyRow(static_cast<long>(rng.Index(static_cast<uint64_t>(size_))), b, out);
}

void ReplayBuffer::Get(long slot, Batch* out) const {
  assert(slot >= 0 && slot < size_);
  Resize(out, 1, obs_dim_, act_dim_);
  CopyRow(slot, 0, out);
}

Status ReplayBuffer::Save(std::ostream& os) const {
  WritePod(os, kMagic);
  WritePod(os, static_cast<int64_t>(capacity_));
  WritePod(os, static_cast<int32_t>(obs_dim_));
  WritePod(os, static_cast<int32_t>(act_dim_));
  WritePod(os, static_cast<int64_t>(next_));
  WritePod(os, static_cast<int64_t>(size_));
  WritePod(os, static_cast<int64_t>(added_));
  const size_t n = static_cast<size_t>(size_);
  WriteFloats(os, obs_, n * obs_dim_);
  WriteFloats(os, next_obs_, n * obs_dim_);
  WriteFloats(os, action_, n * act_dim_);
  WriteFloats(os, reward_, n);
  WriteFloats(os, terminated_, n);
  return os ? Status::Ok() : Status::Error("replay buffer: write failed");
}

Status ReplayBuffer::Load(std::istream& is) {
  uint64_t magic = 0;
  int64_t capacity = 0, next = 0, size = 0, added = 0;
  int32_t obs_dim = 0, act_dim = 0;
  if (!ReadPod(is, &magic) || magic != kMagic) return Status::Error("replay buffer: not a replay buffer");
  if (!ReadPod(is, &capacity) || !ReadPod(is, &obs_dim) || !ReadPod(is, &act_dim) || !ReadPod(is, &next) ||
      !ReadPod(is, &size) || !ReadPod(is, &added)) {
    return Status::Error("replay buffer: truncated header");
  }
  if (capacity != capacity_ || obs_dim != obs_dim_ || act_dim != act_dim_) {
    return Status::Error("replay buffer: saved with capacity " + std::to_string(capacity) + ", dims " +
                         std::to_string(obs_dim) + "/" + std::to_string(act_dim) + "; this one has " +
                         std::to_string(capacity_) + ", " + std::to_string(obs_dim_) + "/" + std::to_string(act_dim_));
  }
  if (size < 0 || size > capacity || next < 0 || next >= capacity || added < size) {
    return Status::Error("replay buffer: inconsistent counters");
  }
  const size_t n = static_cast<size_t>(size);
  if (!ReadFloats(is, &obs_, n * obs_dim_) || !ReadFloats(is, &next_obs_, n * obs_dim_) ||
      !ReadFloats(is, &action_, n * act_dim_) || !ReadFloats(is, &reward_, n) || !ReadFloats(is, &terminated_, n)) {
    return Status::Error("replay buffer: truncated data");
  }
  next_ = next;
  size_ = size;
  added_ = added;
  return Status::Ok();
}

NStepAccumulator::NStepAccumulator(int n, double gamma, int obs_dim, int act_dim)
    : n_(n), gamma_(gamma), obs_dim_(obs_dim), act_dim_(act_dim) {
  assert(n >= 1 && obs_dim > 0 && act_dim > 0);
  if (n > 1) {
    obs_.resize(static_cast<size_t>(n) * obs_dim);
    action_.resize(static_cast<size_t>(n) * act_dim);
    reward_.resize(n);
  }
}

void NStepAccumulator::Emit(const float* next_obs, bool terminated, ReplayBuffer* buffer) {
  double sum = 0.0, discount = 1.0;
  for (int k = 0; k < count_; ++k) {
    sum += discount * reward_[(head_ + k) % n_];
    discount *= gamma_;
  }
  buffer->Add(ObsAt(0), ActionAt(0), static_cast<float>(sum), next_obs, terminated, count_, gamma_);
  head_ = (head_ + 1) % n_;
  --count_;
}

void NStepAccumulator::Push(const float* obs, const float* action, float reward, const float* next_obs,
                            bool terminated, bool episode_end, ReplayBuffer* buffer) {
  if (n_ == 1) {
    buffer->Add(obs, action, reward, next_obs, terminated);
    return;
  }
  std::memcpy(ObsAt(count_), obs, sizeof(float) * obs_dim_);
  std::memcpy(ActionAt(count_), action, sizeof(float) * act_dim_);
  reward_[(head_ + count_) % n_] = reward;
  ++count_;
  if (episode_end) {
    while (count_ > 0) Emit(next_obs, terminated, buffer);
  } else if (count_ == n_) {
    Emit(next_obs, false, buffer);
  }
}

nlohmann::json NStepAccumulator::SaveState() const {
  nlohmann::json out = nlohmann::json::array();
  for (int k = 0; k < count_; ++k) {
    const size_t slot = static_cast<size_t>((head_ + k) % n_);
    out.push_back({{"obs", std::vector<float>(obs_.begin() + slot * obs_dim_, obs_.begin() + (slot + 1) * obs_dim_)},
                   {"action", std::vector<float>(action_.begin() + slot * act_dim_,
                                                 action_.begin() + (slot + 1) * act_dim_)},
                   {"reward", reward_[slot]}});
  }
  return out;
}

Status NStepAccumulator::LoadState(const nlohmann::json& state) {
  if (!state.is_array() || static_cast<int>(state.size()) >= n_) {
    return Status::Error("n-step state: expected a list of fewer than " + std::to_string(n_) + " steps");
  }
  // Read into copies of the ring, so that a bad state leaves the accumulator as it was.
  std::vector<float> obs(obs_.size()), action(action_.size()), reward(reward_.size());
  try {
    for (size_t k = 0; k < state.size(); ++k) {
      const auto o = state[k].at("obs").get<std::vector<float>>(), a = state[k].at("action").get<std::vector<float>>();
      if (static_cast<int>(o.size()) != obs_dim_ || static_cast<int>(a.size()) != act_dim_) {
        return Status::Error("n-step state: a step of other dimensions");
      }
      std::copy(o.begin(), o.end(), obs.begin() + static_cast<std::ptrdiff_t>(k * obs_dim_));
      std::copy(a.begin(), a.end(), action.begin() + static_cast<std::ptrdiff_t>(k * act_dim_));
      reward[k] = state[k].at("reward").get<float>();
    }
  } catch (const nlohmann::json::exception& e) {
    return Status::Error(std::string("n-step state: ") + e.what());
  }
  obs_.swap(obs);
  action_.swap(action);
  reward_.swap(reward);
  head_ = 0;
  count_ = static_cast<int>(state.size());
  return Status::Ok();
}

}  // namespace socnav::rl
