#include "core/eval/mlp_actor.h"

#include <algorithm>
#include <cmath>
#include <fstream>

namespace socnav::eval {
namespace {

Status ReadFloatArray(const nlohmann::json& j, const std::string& key, const std::string& path, size_t expected,
                      float* out) {
  if (!j.contains(key)) return Status::Error(path + "." + key + ": required");
  const auto& a = j.at(key);
  if (!a.is_array() || a.size() != expected) {
    return Status::Error(path + "." + key + ": expected " + std::to_string(expected) + " numbers, got " +
                         (a.is_array() ? std::to_string(a.size()) : std::string("no array")));
  }
  for (size_t i = 0; i < expected; ++i) {
    if (!a[i].is_number()) return Status::Error(path + "." + key + "[" + std::to_string(i) + "]: expected a number");
    out[i] = a[i].get<float>();
  }
  return Status::Ok();
}

Status ReadDim(const nlohmann::json& j, const std::string& key, const std::string& path, int* out) {
  if (!j.contains(key) || !j.at(key).is_number_integer() || j.at(key).get<long>() <= 0 ||
      j.at(key).get<long>() > (1 << 20)) {
    return Status::Error(path + "." + key + ": expected a positive integer");
  }
  *out = j.at(key).get<int>();
  return Status::Ok();
}

template <typename Dense>
Status ReadDense(const nlohmann::json& j, const std::string& path, int expected_in, Dense* d) {
  if (!j.is_object()) return Status::Error(path + ": expected an object");
  int in = 0, out = 0;
  if (Status s = ReadDim(j, "in", path, &in); !s.ok()) return s;
  if (Status s = ReadDim(j, "out", path, &out); !s.ok()) return s;
  if (in != expected_in) {
    return Status::Error(path + ".in: " + std::to_string(in) + ", but the layer before gives " +
                         std::to_string(expected_in));
  }
  d->w.resize(out, in);
  d->b.resize(out);
  if (Status s = ReadFloatArray(j, "weight", path, static_cast<size_t>(in) * out, d->w.data()); !s.ok()) return s;
  return ReadFloatArray(j, "bias", path, out, d->b.data());
}

}  // namespace

Result<MlpActor> MlpActor::FromJson(const nlohmann::json& doc, const std::string& source) {
  MlpActor a;
  if (!doc.is_object()) return Status::Error(source + ": expected an object");
  if (doc.value("format", "") != "socnav-policy/1") {
    return Status::Error(source + ": format: expected \"socnav-policy/1\"");
  }
  if (Status s = ReadDim(doc, "obs_dim", source, &a.obs_dim_); !s.ok()) return s;
  if (Status s = ReadDim(doc, "lidar_beams", source, &a.lidar_beams_); !s.ok()) return s;
  if (!doc.contains("lidar_offset") || !doc["lidar_offset"].is_number_integer() || doc["lidar_offset"].get<int>() < 0 ||
      doc["lidar_offset"].get<int>() + a.lidar_beams_ > a.obs_dim_) {
    return Status::Error(source + ": lidar_offset: expected an integer with offset + lidar_beams <= obs_dim");
  }
  a.lidar_offset_ = doc["lidar_offset"].get<int>();
  if (doc.contains("lidar_history")) {
    const auto& h = doc["lidar_history"];
    if (!h.is_number_integer() || h.get<long>() < 0 || h.get<long>() > 8) {
      return Status::Error(source + ": lidar_history: expected an integer in [0, 8]");
    }
    a.lidar_history_ = h.get<int>();
  }
  float lo[2], hi[2];
  if (Status s = ReadFloatArray(doc, "action_low", source, 2, lo); !s.ok()) return s;
  if (Status s = ReadFloatArray(doc, "action_high", source, 2, hi); !s.ok()) return s;
  for (int i = 0; i < 2; ++i) {
    a.low_[i] = lo[i];
    a.high_[i] = hi[i];
    if (!(hi[i] > lo[i])) return Status::Error(source + ": action_high must exceed action_low");
  }
  if (!doc.contains("lidar_head") || !doc["lidar_head"].is_object()) {
    return Status::Error(source + ": lidar_head: expected an object");
  }
  const auto& head = doc["lidar_head"];
  const std::string type = head.value("type", "");
  int features = a.obs_dim_;
  if (type == "conv") {
    a.conv_head_ = true;
    if (!head.contains("convs") || !head["convs"].is_array() || head["convs"].empty()) {
      return Status::Error(source + ": lidar_head.convs: expected a non-empty array");
    }
    if (head.contains("near_scale")) {
      if (!head["near_scale"].is_number() || !(head["near_scale"].get<double>() > 0.0)) {
        return Status::Error(source + ": lidar_head.near_scale: expected a number > 0");
      }
      a.near_scale_ = head["near_scale"].get<float>();
    }
    if (a.obs_dim_ - a.lidar_history_ * a.lidar_beams_ < a.lidar_offset_ + a.lidar_beams_) {
      return Status::Error(source + ": lidar_history: the previous frames overlap the lidar slice");
    }
    int channels = (1 + a.lidar_history_) * (a.near_scale_ > 0.0f ? 2 : 1), length = a.lidar_beams_;
    if (channels > 1) a.conv_input_.resize(static_cast<size_t>(channels) * a.lidar_beams_);
    for (size_t i = 0; i < head["convs"].size(); ++i) {
      const auto& c = head["convs"][i];
      const std::string path = source + ": lidar_head.convs[" + std::to_string(i) + "]";
      Conv conv;
      if (Status s = ReadDim(c, "in", path, &conv.in); !s.ok()) return s;
      if (Status s = ReadDim(c, "out", path, &conv.out); !s.ok()) return s;
      if (Status s = ReadDim(c, "kernel", path, &conv.kernel); !s.ok()) return s;
      if (Status s = ReadDim(c, "stride", path, &conv.stride); !s.ok()) return s;
      if (conv.in != channels) return Status::Error(path + ".in: expected " + std::to_string(channels));
      if (conv.kernel > length) return Status::Error(path + ".kernel: longer than its input");
      conv.w.resize(static_cast<size_t>(conv.out) * conv.in * conv.kernel);
      conv.b.resize(conv.out);
      if (Status s = ReadFloatArray(c, "weight", path, conv.w.size(), conv.w.data()); !s.ok()) return s;
      if (Status s = ReadFloatArray(c, "bias", path, conv.b.size(), conv.b.data()); !s.ok()) return s;
      channels = conv.out;
      length = (length - conv.kernel) / conv.stride + 1;
      a.convs_.push_back(std::move(conv));
      a.conv_scratch_.emplace_back(static_cast<size_t>(channels) * length);
    }
    if (!head.contains("linear")) return Status::Error(source + ": lidar_head.linear: required");
    if (Status s = ReadDense(head["linear"], source + ": lidar_head.linear", channels * length, &a.conv_linear_);
        !s.ok())
      return s;
    features = a.obs_dim_ - (1 + a.lidar_history_) * a.lidar_beams_ + static_cast<int>(a.conv_linear_.b.size());
  } else if (type != "mlp") {
    return Status::Error(source + ": lidar_head.type: expected \"mlp\" or \"conv\", got \"" + type + "\"");
  } else if (head.contains("near_scale")) {
    if (!head["near_scale"].is_number() || !(head["near_scale"].get<double>() > 0.0)) {
      return Status::Error(source + ": lidar_head.near_scale: expected a number > 0");
    }
    a.near_scale_ = head["near_scale"].get<float>();
    features += a.lidar_beams_;
  }
  if (!doc.contains("trunk") || !doc["trunk"].is_array() || doc["trunk"].empty()) {
    return Status::Error(source + ": trunk: expected a non-empty array");
  }
  a.scratch_.emplace_back(features);
  for (size_t i = 0; i < doc["trunk"].size(); ++i) {
    Dense d;
    if (Status s = ReadDense(doc["trunk"][i], source + ": trunk[" + std::to_string(i) + "]", features, &d); !s.ok())
      return s;
    features = static_cast<int>(d.b.size());
    a.trunk_.push_back(std::move(d));
    a.scratch_.emplace_back(features);
  }
  if (!doc.contains("mean")) return Status::Error(source + ": mean: required");
  if (Status s = ReadDense(doc["mean"], source + ": mean", features, &a.mean_); !s.ok()) return s;
  if (a.mean_.b.size() != 2) return Status::Error(source + ": mean.out: expected 2");
  if (doc.contains("info")) a.info_ = doc["info"];
  return a;
}

Result<MlpActor> MlpActor::Load(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::Error(path + ": cannot open");
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(in);
  } catch (const std::exception& e) {
    return Status::Error(path + ": not JSON: " + e.what());
  }
  return FromJson(doc, path);
}

std::array<float, 2> MlpActor::Mean(const float* obs) const {
  Eigen::VectorXf& x = scratch_[0];
  if (!conv_head_) {
    x.head(obs_dim_) = Eigen::Map<const Eigen::VectorXf>(obs, obs_dim_);
    if (near_scale_ > 0.0f) {
      const float k = -1.0f / near_scale_;
      for (int i = 0; i < lidar_beams_; ++i) x[obs_dim_ + i] = std::exp(obs[lidar_offset_ + i] * k);
    }
  } else {
    // Convolutions over the lidar slice; layout channel-major (c * length + t), as torch flattens (C, L).
    // Input channels: the current ranges, the previous frames', then (near_scale) exp(-x / near_scale) of each.
    const int frames = 1 + lidar_history_, history = obs_dim_ - lidar_history_ * lidar_beams_;
    const float* input = obs + lidar_offset_;
    int length = lidar_beams_;
    if (!conv_input_.empty()) {
      const size_t span = static_cast<size_t>(frames) * length;
      std::copy(input, input + length, conv_input_.begin());
      std::copy(obs + history, obs + history + span - length, conv_input_.begin() + length);
      if (near_scale_ > 0.0f) {
        const float k = -1.0f / near_scale_;
        for (size_t i = 0; i < span; ++i) conv_input_[span + i] = std::exp(conv_input_[i] * k);
      }
      input = conv_input_.data();
    }
    for (size_t l = 0; l < convs_.size(); ++l) {
      const Conv& c = convs_[l];
      const int out_len = (length - c.kernel) / c.stride + 1;
      float* out = conv_scratch_[l].data();
      for (int o = 0; o < c.out; ++o) {
        for (int t = 0; t < out_len; ++t) {
          float acc = c.b[o];
          for (int i = 0; i < c.in; ++i) {
            const float* w = &c.w[(static_cast<size_t>(o) * c.in + i) * c.kernel];
            const float* in = input + static_cast<size_t>(i) * length + static_cast<size_t>(t) * c.stride;
            for (int k = 0; k < c.kernel; ++k) acc += w[k] * in[k];
          }
          out[static_cast<size_t>(o) * out_len + t] = acc > 0.0f ? acc : 0.0f;
        }
      }
      input = out;
      length = out_len;
    }
    const int flat = static_cast<int>(conv_linear_.w.cols());
    Eigen::VectorXf lidar_features =
        (conv_linear_.w * Eigen::Map<const Eigen::VectorXf>(input, flat) + conv_linear_.b).cwiseMax(0.0f);
    const int rest = history - lidar_offset_ - lidar_beams_;
    x.head(lidar_offset_) = Eigen::Map<const Eigen::VectorXf>(obs, lidar_offset_);
    x.segment(lidar_offset_, rest) = Eigen::Map<const Eigen::VectorXf>(obs + lidar_offset_ + lidar_beams_, rest);
    x.tail(lidar_features.size()) = lidar_features;
  }
  for (size_t l = 0; l < trunk_.size(); ++l) {
    scratch_[l + 1].noalias() = trunk_[l].w * scratch_[l];
    scratch_[l + 1] = (scratch_[l + 1] + trunk_[l].b).cwiseMax(0.0f);
  }
  Eigen::Vector2f m = mean_.w * scratch_.back() + mean_.b;
  return {m[0], m[1]};
}

std::array<double, 2> MlpActor::Act(const float* obs) const {
  const std::array<float, 2> m = Mean(obs);
  std::array<double, 2> a;
  for (int i = 0; i < 2; ++i) a[i] = low_[i] + 0.5 * (std::tanh(static_cast<double>(m[i])) + 1.0) * (high_[i] - low_[i]);
  return a;
}

}  // namespace socnav::eval
