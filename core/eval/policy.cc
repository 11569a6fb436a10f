#include "core/eval/policy.h"

#include <map>
#include <mutex>

#include "core/base/json_util.h"
#include "core/env/lidar_history.h"
#include "core/env/nav_env.h"
#include "core/eval/mlp_actor.h"

namespace socnav::eval {
namespace {

std::mutex& RegistryMutex() {
  static std::mutex m;
  return m;
}
std::map<std::string, PolicyFactory>& Registry() {
  static std::map<std::string, PolicyFactory> r;
  return r;
}

// A trained SAC actor: the deterministic (mean) action of policy.json through the Eigen actor, with the
// lidar history the actor was trained with.
class SacPolicy : public Policy {
 public:
  explicit SacPolicy(MlpActor actor)
      : actor_(std::move(actor)), history_(actor_.lidar_history()), obs_(history_.dim()) {}
  std::string Name() const override { return "sac"; }
  void BeginEpisode(const env::NavEnv& env) override { history_.Start(env.Observation()); }
  env::Action Act(const env::NavEnv& env) override {
    history_.Compose(env.Observation(), obs_.data());
    history_.Advance(env.Observation());
    const auto a = actor_.Act(obs_.data());
    return {a[0], a[1]};
  }

 private:
  MlpActor actor_;
  env::LidarHistory history_;
  std::vector<float> obs_;
};

}  // namespace

void RegisterBaseline(const std::string& name, PolicyFactory factory) {
  std::lock_guard<std::mutex> lock(RegistryMutex());
  Registry()[name] = std::move(factory);
}

std::vector<std::string> RegisteredBaselines() {
  std::lock_guard<std::mutex> lock(RegistryMutex());
  std::vector<std::string> names;
  for (const auto& [name, f] : Registry()) names.push_back(name);
  return names;
}

Result<std::unique_ptr<Policy>> MakePolicy(const nlohmann::json& spec, const std::string& path) {
  if (!spec.is_object()) return Status::Error(path + ": expected an object");
  std::string type;
  if (Status s = json_util::ReadString(spec, "type", path, &type, true); !s.ok()) return s;
  if (type == "sac") {
    if (Status s = json_util::CheckKeys(spec, path, {"type", "path", "name"}); !s.ok()) return s;
    std::string file;
    if (Status s = json_util::ReadString(spec, "path", path, &file, true); !s.ok()) return s;
    auto actor = MlpActor::Load(file);
    if (!actor.ok()) return actor.status().Context(path + ".path");
    const int expected = env::LidarHistory::Dim(actor->lidar_history());
    if (actor->obs_dim() != expected) {
      return Status::Error(path + ".path: " + file + " expects observations of " + std::to_string(actor->obs_dim()) +
                           " floats, the environment with " + std::to_string(actor->lidar_history()) +
                           " previous lidar frames gives " + std::to_string(expected));
    }
    return std::unique_ptr<Policy>(std::make_unique<SacPolicy>(std::move(*actor)));
  }
  if (type == "baseline") {
    std::string name;
    if (Status s = json_util::ReadString(spec, "name", path, &name, true); !s.ok()) return s;
    PolicyFactory factory;
    {
      std::lock_guard<std::mutex> lock(RegistryMutex());
      auto it = Registry().find(name);
      if (it != Registry().end()) factory = it->second;
    }
    if (!factory) {
      std::string known;
      for (const auto& n : RegisteredBaselines()) known += (known.empty() ? "" : ", ") + n;
      return Status::Error(path + ".name: unknown baseline \"" + name + "\" (registered: " +
                           (known.empty() ? "none" : known) + ")");
    }
    return factory(spec);
  }
  return Status::Error(path + ".type: expected \"sac\" or \"baseline\", got \"" + type + "\"");
}

}  // namespace socnav::eval
