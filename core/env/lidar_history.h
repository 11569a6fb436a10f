// LidarHistory: an agent's short memory of its lidar. The agent observation is the environment's
// observation followed by the lidar ranges of the `frames` previous steps, most recent first:
//
//   [obs_t (kObsDim floats), lidar_{t-1} (kLidarBeams), ..., lidar_{t-frames} (kLidarBeams)]
//
// so a policy can tell a pedestrian walking towards it from one standing still (0.25 s between frames: a
// pedestrian at 2 m/s moves 0.5 m). At an episode's first step every previous frame is the first frame
// (nothing has moved yet). frames = 0 gives the environment's observation unchanged.
//
// Use, per environment: Start(first obs); then each step Compose(obs_t) -> act -> Advance(obs_t) ->
// Compose(obs_{t+1}) for the next observation (also the o' of a transition); Start again after a reset.
#pragma once

#include <vector>

#include <nlohmann/json.hpp>

#include "core/base/status.h"

namespace socnav::env {

class LidarHistory {
 public:
  explicit LidarHistory(int frames = 0);

  int frames() const { return frames_; }
  // Floats of the agent observation: kObsDim + frames * kLidarBeams.
  int dim() const;
  static int Dim(int frames);

  // Begins an episode at observation `obs` (kObsDim floats): every previous frame becomes obs's lidar.
  void Start(const float* obs);
  // Begins mid-episode at observation `obs` (a failure restart, VectorEnv::RestartPast): `before` are the
  // observations that came before it, oldest first, the last `frames` of them or all since the episode's start
  // when fewer; the history is then the one the episode had at `obs`. No `before` is Start(obs).
  void StartMidEpisode(const std::vector<std::vector<float>>& before, const float* obs);
  // Writes the agent observation for environment observation `obs` to out (dim() floats).
  void Compose(const float* obs, float* out) const;
  // `obs` is now the past: its lidar becomes the most recent previous frame.
  void Advance(const float* obs);

  // The previous frames, for checkpoints (exact: floats round-trip through JSON numbers).
  nlohmann::json SaveState() const;
  Status LoadState(const nlohmann::json& state);

 private:
  int frames_ = 0;
  std::vector<float> past_;  // frames x kLidarBeams, most recent first
};

// Reflects an agent observation with `frames` previous lidar frames, in place, in the robot's heading axis:
// what the robot would observe at the mirror image of its pose in the mirror image of its world (y -> -y in
// the robot frame). The goal bearing's sine and every waypoint's y change sign, and every lidar frame is read
// backwards (beam i, at -fov/2 + i fov / (beams - 1), becomes beam beams - 1 - i). Twice is the identity.
void MirrorAgentObservation(float* obs, int frames);

}  // namespace socnav::env
