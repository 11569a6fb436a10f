// MlpActor: the trained SAC actor's deterministic action (tanh of the Gaussian mean, scaled to the action
// bounds) in plain Eigen/C++, read from policy.json. No torch: evaluation jobs and baselines link this.
//
// policy.json (format "socnav-policy/1", written by core/rl's exporter):
//   {"format": "socnav-policy/1", "obs_dim": 143, "action_low": [v_min, -w_max], "action_high": [v_max, w_max],
//    "lidar_offset": 3, "lidar_beams": 128, "lidar_history": 0,
//    "lidar_head": {"type": "mlp"} | {"type": "mlp", "near_scale": s}
//               | {"type": "conv", "convs": [{"in", "out", "kernel", "stride", "weight", "bias"}, ...],
//                  "linear": {"in", "out", "weight", "bias"}[, "near_scale": s]},
//    "trunk": [{"in", "out", "weight", "bias"}, ...], "mean": {"in", "out": 2, "weight", "bias"},
//    "info": {...}}
// lidar_history (optional, default 0): the observation is the environment's followed by that many previous
// lidar frames (core/env/lidar_history.h); the caller keeps them. Weights are row-major (out x in; convolutions out x in x kernel), as torch stores them. With "mlp" the
// trunk reads the whole observation, followed, with near_scale (> 0), by exp(-x / near_scale) of each of
// its lidar values x. With "conv" the input channels are the lidar slice, the lidar_history previous frames,
// and with near_scale exp(-x / near_scale) of each of those (the first convolution's "in" counts them); they
// go through the convolutions (no padding,
// ReLU after each), is flattened channel-major, through `linear` and a ReLU, and the trunk reads
// [observation without the lidar slice and the previous frames, lidar features]. Every trunk layer is
// followed by a ReLU; `mean`
// is not.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "core/base/status.h"

namespace socnav::eval {

class MlpActor {
 public:
  // Errors name the field ("policy.json: trunk[1].weight: expected 65536 numbers, got 100").
  static Result<MlpActor> FromJson(const nlohmann::json& doc, const std::string& source = "policy.json");
  static Result<MlpActor> Load(const std::string& path);

  int obs_dim() const { return obs_dim_; }
  int lidar_history() const { return lidar_history_; }
  const nlohmann::json& info() const { return info_; }

  // The pre-squash mean of the Gaussian (2 values) for one observation of obs_dim() floats.
  // Not thread-safe (uses scratch buffers); copy the actor per thread.
  std::array<float, 2> Mean(const float* obs) const;
  // The deterministic action in env units: low + (tanh(mean) + 1) / 2 * (high - low).
  std::array<double, 2> Act(const float* obs) const;

 private:
  using Matrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  struct Dense { Matrix w; Eigen::VectorXf b; };
  struct Conv { int in = 0, out = 0, kernel = 0, stride = 1; std::vector<float> w, b; };

  int obs_dim_ = 0;
  int lidar_offset_ = 0, lidar_beams_ = 0;
  int lidar_history_ = 0;
  bool conv_head_ = false;
  float near_scale_ = 0.0f;  // > 0: near-field lidar features (mlp: after the observation; conv: channel 1)
  std::vector<Conv> convs_;
  Dense conv_linear_;
  std::vector<Dense> trunk_;
  Dense mean_;
  std::array<double, 2> low_{}, high_{};
  nlohmann::json info_;
  mutable std::vector<Eigen::VectorXf> scratch_;
  mutable std::vector<std::vector<float>> conv_scratch_;
  mutable std::vector<float> conv_input_;  // conv with more than one input channel: the channels
};

}  // namespace socnav::eval
