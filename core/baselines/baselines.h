// The baseline policies of the paper's comparisons, registered by name with the evaluation protocol:
//   "ros-nav": the move_base analogue (ros_nav.h), "orca": the ORCA-driven robot (orca_policy.h).
// An eval spec names one as {"type": "baseline", "name": "ros-nav", "params": {...}} (docs/baselines.md).
#pragma once

namespace socnav::baselines {

// Registers every baseline with eval::RegisterBaseline. Idempotent; call once at start-up (the worker does).
void RegisterAll();

}  // namespace socnav::baselines
