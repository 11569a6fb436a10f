#include "core/baselines/baselines.h"

#include <memory>

#include "core/baselines/orca_policy.h"
#include "core/baselines/ros_nav.h"
#include "core/eval/policy.h"

namespace socnav::baselines {

namespace {

// Registers `name` as a policy of type P built from the spec's optional "params" (Params::FromJson).
template <typename P, typename Params>
void Register(const std::string& name) {
  eval::RegisterBaseline(name, [](const nlohmann::json& spec) -> Result<std::unique_ptr<eval::Policy>> {
    auto it = spec.find("params");
    auto params = Params::FromJson(it != spec.end() ? *it : nlohmann::json());
    if (!params.ok()) return params.status().Context("policy");
    return std::unique_ptr<eval::Policy>(std::make_unique<P>(*params));
  });
}

}  // namespace

void RegisterAll() {
  Register<RosNavPolicy, RosNavParams>("ros-nav");
  Register<OrcaPolicy, OrcaPolicyParams>("orca");
}

}  // namespace socnav::baselines
