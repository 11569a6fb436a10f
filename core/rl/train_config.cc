#include "core/rl/train_config.h"

#include <sstream>

#include "core/base/json_util.h"

namespace socnav::rl {

using json_util::CheckKeys;
using json_util::Join;
using json_util::ReadInt;
using json_util::ReadNumber;
using json_util::ReadString;

namespace {

Status ReadIntInto(const nlohmann::json& j, const char* key, const std::string& path, long lo, long hi, int* out) {
  long v = *out;
  Status s = ReadInt(j, key, path, lo, hi, &v, false);
  if (s.ok()) *out = static_cast<int>(v);
  return s;
}

Status ReadSac(const nlohmann::json& j, const std::string& path, SacConfig* c) {
  if (Status s = CheckKeys(j, path,
                           {"batch_size", "hidden", "critic_hidden", "hidden_layers", "lidar_head", "conv_channels", "conv_features", "lidar_near",
                            "lidar_history", "n_step", "critic_pedestrians", "critic_norm", "mirror",
                            "gamma", "tau", "actor_lr", "critic_lr", "alpha_lr", "init_alpha", "target_entropy",
                            "updates_per_step", "warmup_steps", "buffer_size", "threads", "log_std_min",
                            "log_std_max", "engine"});
      !s.ok())
    return s;
  Status s;
  if (!(s = ReadIntInto(j, "batch_size", path, 1, 65536, &c->batch_size)).ok()) return s;
  if (!(s = ReadIntInto(j, "hidden", path, 1, 4096, &c->hidden)).ok()) return s;
  if (!(s = ReadIntInto(j, "critic_hidden", path, 0, 4096, &c->critic_hidden)).ok()) return s;
  if (!(s = ReadIntInto(j, "hidden_layers", path, 1, 8, &c->hidden_layers)).ok()) return s;
  if (!(s = ReadString(j, "lidar_head", path, &c->lidar_head, false)).ok()) return s;
  if (!(s = ReadIntInto(j, "conv_channels", path, 1, 256, &c->conv_channels)).ok()) return s;
  if (!(s = ReadIntInto(j, "conv_features", path, 1, 1024, &c->conv_features)).ok()) return s;
  if (c->lidar_head == "conv" && !j.contains("lidar_near")) c->lidar_near = 0.0;  // the conv head's default
  if (!(s = ReadNumber(j, "lidar_near", path, 0.0, 10.0, &c->lidar_near, false)).ok()) return s;
  if (!(s = ReadIntInto(j, "lidar_history", path, 0, 8, &c->lidar_history)).ok()) return s;
  if (!(s = ReadNumber(j, "gamma", path, 0.0, 0.9999999, &c->gamma, false)).ok()) return s;
  if (!(s = ReadIntInto(j, "n_step", path, 1, 10, &c->n_step)).ok()) return s;
  if (!(s = ReadIntInto(j, "critic_pedestrians", path, 0, 16, &c->critic_pedestrians)).ok()) return s;
  if (!(s = ReadString(j, "critic_norm", path, &c->critic_norm, false)).ok()) return s;
  if (!(s = ReadNumber(j, "mirror", path, 0.0, 1.0, &c->mirror, false)).ok()) return s;
  if (!(s = ReadNumber(j, "tau", path, 1e-9, 1.0, &c->tau, false)).ok()) return s;
  if (!(s = ReadNumber(j, "actor_lr", path, 1e-12, 1.0, &c->actor_lr, false)).ok()) return s;
  if (!(s = ReadNumber(j, "critic_lr", path, 1e-12, 1.0, &c->critic_lr, false)).ok()) return s;
  if (!(s = ReadNumber(j, "alpha_lr", path, 0.0, 1.0, &c->alpha_lr, false)).ok()) return s;
  if (!(s = ReadNumber(j, "init_alpha", path, 1e-9, 1e3, &c->init_alpha, false)).ok()) return s;
  if (!(s = ReadNumber(j, "target_entropy", path, -100.0, 100.0, &c->target_entropy, false)).ok()) return s;
  if (!(s = ReadNumber(j, "updates_per_step", path, 1e-6, 16.0, &c->updates_per_step, false)).ok()) return s;
  if (!(s = ReadInt(j, "warmup_steps", path, 0, 1000000000, &c->warmup_steps, false)).ok()) return s;
  if (!(s = ReadInt(j, "buffer_size", path, 1, 100000000, &c->buffer_size, false)).ok()) return s;
  if (!(s = ReadIntInto(j, "threads", path, 1, 64, &c->threads)).ok()) return s;
  if (!(s = ReadNumber(j, "log_std_min", path, -20.0, 5.0, &c->log_std_min, false)).ok()) return s;
  if (!(s = ReadNumber(j, "log_std_max", path, -20.0, 5.0, &c->log_std_max, false)).ok()) return s;
  if (!(s = ReadString(j, "engine", path, &c->engine, false)).ok()) return s;
  return c->Validate().Context(path);
}

}  // namespace

Status SacConfig::Validate() const {
  if (lidar_head != "mlp" && lidar_head != "conv") {
    return Status::Error("lidar_head: must be \"mlp\" or \"conv\", got \"" + lidar_head + "\"");
  }
  if (engine != "fused" && engine != "torch") {
    return Status::Error("engine: must be \"fused\" or \"torch\", got \"" + engine + "\"");
  }
  if (n_step < 1 || n_step > 10) return Status::Error("n_step: must be in [1, 10], got " + std::to_string(n_step));
  if (critic_pedestrians < 0 || critic_pedestrians > 16) {
    return Status::Error("critic_pedestrians: must be in [0, 16], got " + std::to_string(critic_pedestrians));
  }
  if (critic_norm != "none" && critic_norm != "layer") {
    return Status::Error("critic_norm: must be \"none\" or \"layer\", got \"" + critic_norm + "\"");
  }
  if (!(mirror >= 0.0 && mirror <= 1.0)) return Status::Error("mirror: must be in [0, 1], got " + std::to_string(mirror));
  if (buffer_size < batch_size) {
    return Status::Error("buffer_size: " + std::to_string(buffer_size) + " is below batch_size " +
                         std::to_string(batch_size));
  }
  if (log_std_min >= log_std_max) return Status::Error("log_std_min: must be below log_std_max");
  return Status::Ok();
}

Result<TrainConfig> TrainConfig::FromJson(const nlohmann::json& spec) {
  TrainConfig c;
  if (Status s = CheckKeys(spec, "",
                           {"kind", "name", "seed", "layouts", "layout_sampling", "layout_sampling_average",
                            "restart_failures", "restart_back", "pedestrians", "pedestrians_fit", "env_steps",
                            "num_envs", "env_threads", "eval_every", "eval_episodes", "eval_pedestrians",
                            "checkpoint_every", "log_every", "sac", "env"});
      !s.ok())
    return s;
  Status s;
  std::string kind = "train";
  if (!(s = ReadString(spec, "kind", "", &kind, false)).ok()) return s;
  if (kind != "train") return Status::Error("kind: expected \"train\", got \"" + kind + "\"");
  if (!(s = ReadString(spec, "name", "", &c.name, false)).ok()) return s;
  if (spec.contains("seed")) {
    const auto& v = spec["seed"];
    if (!v.is_number_integer() || (v.is_number_integer() && !v.is_number_unsigned() && v.get<long long>() < 0)) {
      return Status::Error("seed: expected a non-negative integer, got " + std::string(json_util::TypeName(v)));
    }
    c.seed = v.get<uint64_t>();
  }
  if (!spec.contains("layouts")) return Status::Error("layouts: required");
  const auto& layouts = spec["layouts"];
  if (!layouts.is_array() || layouts.empty()) return Status::Error("layouts: expected a non-empty array of names");
  for (size_t i = 0; i < layouts.size(); ++i) {
    if (!layouts[i].is_string()) return Status::Error(Join("layouts", i) + ": expected a string");
    c.layouts.push_back(layouts[i].get<std::string>());
  }
  if (!(s = ReadString(spec, "layout_sampling", "", &c.layout_sampling, false)).ok()) return s;
  if (c.layout_sampling != "uniform" && c.layout_sampling != "failures") {
    return Status::Error("layout_sampling: expected \"uniform\" or \"failures\", got \"" + c.layout_sampling + "\"");
  }
  if (spec.contains("layout_sampling_average") && c.layout_sampling != "failures") {
    return Status::Error("layout_sampling_average: only with layout_sampling \"failures\" (it is \"" +
                         c.layout_sampling + "\")");
  }
  if (!(s = ReadNumber(spec, "layout_sampling_average", "", 1e-6, 1.0, &c.layout_sampling_average, false)).ok())
    return s;
  if (!(s = ReadNumber(spec, "restart_failures", "", 0.0, 1.0, &c.restart_failures, false)).ok()) return s;
  if (spec.contains("restart_back") && !(c.restart_failures > 0.0)) {
    return Status::Error("restart_back: only with restart_failures above 0");
  }
  if (!(s = ReadNumber(spec, "restart_back", "", 1e-6, 30.0, &c.restart_back, false)).ok()) return s;
  if (spec.contains("pedestrians")) {
    const auto& p = spec["pedestrians"];
    if (p.is_number_integer()) {
      long v = p.get<long>();
      if (v < -1 || v > 64) return Status::Error("pedestrians: " + std::to_string(v) + " is out of range [-1, 64]");
      c.pedestrians_min = c.pedestrians_max = static_cast<int>(v);
    } else if (p.is_array() && p.size() == 2 && p[0].is_number_integer() && p[1].is_number_integer()) {
      long lo = p[0].get<long>(), hi = p[1].get<long>();
      if (lo < 0 || hi < lo || hi > 64) {
        return Status::Error("pedestrians: [min, max] needs 0 <= min <= max <= 64, got [" + std::to_string(lo) + ", " +
                             std::to_string(hi) + "]");
      }
      c.pedestrians_min = static_cast<int>(lo);
      c.pedestrians_max = static_cast<int>(hi);
    } else {
      return Status::Error("pedestrians: expected a count or [min, max]");
    }
  }
  if (!(s = ReadString(spec, "pedestrians_fit", "", &c.pedestrians_fit, false)).ok()) return s;
  if (c.pedestrians_fit != "all" && c.pedestrians_fit != "layout") {
    return Status::Error("pedestrians_fit: must be \"all\" or \"layout\", got \"" + c.pedestrians_fit + "\"");
  }
  if (c.pedestrians_fit == "layout" && c.pedestrians_min < 0) {
    return Status::Error("pedestrians_fit: \"layout\" needs pedestrians (a count or [min, max])");
  }
  if (!(s = ReadInt(spec, "env_steps", "", 1, 100000000000L, &c.env_steps, false)).ok()) return s;
  if (!(s = ReadIntInto(spec, "num_envs", "", 1, 256, &c.num_envs)).ok()) return s;
  if (!(s = ReadIntInto(spec, "env_threads", "", 1, 64, &c.env_threads)).ok()) return s;
  if (!(s = ReadInt(spec, "eval_every", "", 0, 100000000000L, &c.eval_every, false)).ok()) return s;
  if (!(s = ReadIntInto(spec, "eval_episodes", "", 0, 100000, &c.eval_episodes)).ok()) return s;
  if (!(s = ReadIntInto(spec, "eval_pedestrians", "", -1, 64, &c.eval_pedestrians)).ok()) return s;
  if (!(s = ReadInt(spec, "checkpoint_every", "", 0, 100000000000L, &c.checkpoint_every, false)).ok()) return s;
  if (!(s = ReadInt(spec, "log_every", "", 1, 100000000000L, &c.log_every, false)).ok()) return s;
  if (spec.contains("sac")) {
    if (!(s = ReadSac(spec["sac"], "sac", &c.sac)).ok()) return s;
  }
  if (spec.contains("env")) {
    if (!spec["env"].is_object()) return Status::Error("env: expected an object");
    c.env = spec["env"];
  }
  return c;
}

nlohmann::json TrainConfig::ToJson() const {
  nlohmann::json sac_json = {{"batch_size", sac.batch_size},
                             {"hidden", sac.hidden},
                             {"critic_hidden", sac.critic_hidden},
                             {"hidden_layers", sac.hidden_layers},
                             {"lidar_head", sac.lidar_head},
                             {"conv_channels", sac.conv_channels},
                             {"conv_features", sac.conv_features},
                             {"lidar_near", sac.lidar_near},
                             {"lidar_history", sac.lidar_history},
                             {"n_step", sac.n_step},
                             {"critic_pedestrians", sac.critic_pedestrians},
                             {"critic_norm", sac.critic_norm},
                             {"mirror", sac.mirror},
                             {"gamma", sac.gamma},
                             {"tau", sac.tau},
                             {"actor_lr", sac.actor_lr},
                             {"critic_lr", sac.critic_lr},
                             {"alpha_lr", sac.alpha_lr},
                             {"init_alpha", sac.init_alpha},
                             {"target_entropy", sac.target_entropy},
                             {"updates_per_step", sac.updates_per_step},
                             {"warmup_steps", sac.warmup_steps},
                             {"buffer_size", sac.buffer_size},
                             {"threads", sac.threads},
                             {"log_std_min", sac.log_std_min},
                             {"log_std_max", sac.log_std_max},
                             {"engine", sac.engine}};
  nlohmann::json peds = pedestrians_min == pedestrians_max ? nlohmann::json(pedestrians_min)
                                                           : nlohmann::json::array({pedestrians_min, pedestrians_max});
  nlohmann::json j = {{"kind", "train"},
          {"name", name},
          {"seed", seed},
          {"layouts", layouts},
          {"layout_sampling", layout_sampling},
          {"pedestrians", peds},
          {"env_steps", env_steps},
          {"num_envs", num_envs},
          {"env_threads", env_threads},
          {"eval_every", eval_every},
          {"eval_episodes", eval_episodes},
          {"eval_pedestrians", eval_pedestrians},
          {"checkpoint_every", checkpoint_every},
          {"log_every", log_every},
          {"sac", sac_json},
          {"env", env}};
  if (layout_sampling == "failures") j["layout_sampling_average"] = layout_sampling_average;
  j["restart_failures"] = restart_failures;
  if (restart_failures > 0.0) j["restart_back"] = restart_back;
  if (pedestrians_fit == "layout") j["pedestrians_fit"] = pedestrians_fit;
  return j;
}

}  // namespace socnav::rl
