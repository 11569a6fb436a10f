#include "core/baselines/baselines.h"

#include "core/baselines/orca_policy.h"
#include "core/baselines/ros_nav.h"

namespace socnav::baselines {

void RegisterAll() {
  RegisterRosNav();
  RegisterOrca();
}

}  // namespace socnav::baselines
