// VectorEnv: N environments stepped together with auto-reset, for the trainer.
//
// Slot i draws its episodes from its own generator seeded DeriveSeed(seed, i): each episode picks a layout of
// the set, a pedestrian count, and an episode seed. So slot i's episodes do not depend on N or on threads.
#pragma once

#include <memory>
#include <vector>

#include "core/env/nav_env.h"

namespace socnav::env {

class VectorEnv {
 public:
  // `scenes`: the training set (one episode's layout is drawn uniformly from it). Not thread-safe: the trainer
  // overlaps stepping with learning on its own threads.
  VectorEnv(std::vector<std::shared_ptr<const Scene>> scenes, int num_envs, const EnvConfig& config,
            uint64_t seed);
  ~VectorEnv();

  // Resets every slot. Fails when a layout cannot host an episode.
  Status Reset();
  // Steps every slot with actions[i]. A slot whose episode ended is reset right away: Observation(i) is then
  // the new episode's first observation and FinalObservation(i) the last one of the ended episode.
  Status Step(const std::vector<Action>& actions);

  int size() const;
  const float* Observation(int i) const;
  const float* FinalObservation(int i) const;
  const StepResult& LastResult(int i) const;
  // Metrics of the episode slot i finished in the last Step, or nullptr.
  const EpisodeMetrics* Finished(int i) const;
  const NavEnv& Env(int i) const;  // the slot's current environment

  // Counters and generator states, for checkpoints.
  nlohmann::json SaveState() const;
  Status LoadState(const nlohmann::json& state);  // resets every slot into the episode it was in at save

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace socnav::env
