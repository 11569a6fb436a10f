#include "core/env/lidar_history.h"

#include <algorithm>
#include <cstring>

#include "core/env/env.h"

namespace socnav::env {

LidarHistory::LidarHistory(int frames)
    : frames_(std::max(frames, 0)), past_(static_cast<size_t>(frames_) * kLidarBeams, 0.0f) {}

int LidarHistory::Dim(int frames) { return kObsDim + std::max(frames, 0) * kLidarBeams; }
int LidarHistory::dim() const { return Dim(frames_); }

void LidarHistory::Start(const float* obs) {
  for (int f = 0; f < frames_; ++f) {
    std::memcpy(&past_[static_cast<size_t>(f) * kLidarBeams], obs + kLidarOffset, sizeof(float) * kLidarBeams);
  }
}

void LidarHistory::StartMidEpisode(const std::vector<std::vector<float>>& before, const float* obs) {
  if (before.empty()) {
    Start(obs);
    return;
  }
  Start(before.front().data());  // the frames before the first kept one were the episode's first, or are dropped
  for (const std::vector<float>& o : before) Advance(o.data());
}

void LidarHistory::Compose(const float* obs, float* out) const {
  std::memcpy(out, obs, sizeof(float) * kObsDim);
  if (frames_ > 0) std::memcpy(out + kObsDim, past_.data(), sizeof(float) * past_.size());
}

void LidarHistory::Advance(const float* obs) {
  if (frames_ == 0) return;
  std::memmove(&past_[kLidarBeams], past_.data(), sizeof(float) * (past_.size() - kLidarBeams));
  std::memcpy(past_.data(), obs + kLidarOffset, sizeof(float) * kLidarBeams);
}

void MirrorAgentObservation(float* obs, int frames) {
  obs[kGoalOffset + 2] = -obs[kGoalOffset + 2];
  for (int k = 0; k < kNumWaypoints; ++k) obs[kWaypointOffset + 2 * k + 1] = -obs[kWaypointOffset + 2 * k + 1];
  std::reverse(obs + kLidarOffset, obs + kLidarOffset + kLidarBeams);
  for (int f = 0; f < frames; ++f) {
    float* past = obs + kObsDim + static_cast<size_t>(f) * kLidarBeams;
    std::reverse(past, past + kLidarBeams);
  }
}

nlohmann::json LidarHistory::SaveState() const { return past_; }

Status LidarHistory::LoadState(const nlohmann::json& state) {
  if (!state.is_array() || state.size() != past_.size()) {
    return Status::Error("lidar history: expected " + std::to_string(past_.size()) + " numbers");
  }
  for (size_t i = 0; i < past_.size(); ++i) {
    if (!state[i].is_number()) return Status::Error("lidar history: entry " + std::to_string(i) + " is not a number");
    past_[i] = state[i].get<float>();
  }
  return Status::Ok();
}

}  // namespace socnav::env
