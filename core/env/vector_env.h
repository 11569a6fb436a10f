// VectorEnv: N environments stepped together with auto-reset, for the trainer.
//
// Slot i draws its episodes from its own generator seeded DeriveSeed(seed, i): each episode picks a layout of
// the set, a pedestrian count, and an episode seed. So slot i's episodes do not depend on N or on threads
// (with uniform layout sampling; with "failures" the layout weights are shared by the slots).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/env/nav_env.h"

namespace socnav::env {

// How an episode picks its layout from the training set.
//   uniform: each layout alike (the paper's multi-layout training: "randomly located in one of the layouts").
//   failures: in proportion to 0.1 + the layout's recent failure rate (an exponential average over its
//     episodes, weight `average` per episode, 0.02 by default, starting at 1), so that layouts the policy has
//     mastered give their share to those it has not; a mastered layout keeps at least 0.1 / (0.1 n + sum of
//     rates) of the draws. At 0.02 the average remembers about 50 of a layout's episodes, so a training that
//     gives each layout fewer than that hardly departs from uniform; a larger weight forgets faster.
enum class LayoutSampling { kUniform, kFailures };
// "uniform" / "failures"; false for other names.
bool ParseLayoutSampling(const std::string& name, LayoutSampling* out);

// The draw of a layout index, and the failure rates "failures" keeps.
class LayoutSampler {
 public:
  // `average`: the weight of a layout's latest episode in its failure rate, in (0, 1].
  LayoutSampler(int layouts, LayoutSampling mode, double average = kAverage);
  LayoutSampling mode() const { return mode_; }
  // uniform: rng.Index(layouts), exactly; failures: one rng.Uniform() against the weights.
  int Draw(Rng& rng) const;
  // An episode of `layout` ended; only "failures" keeps anything.
  void Record(int layout, bool success);
  const std::vector<double>& failure_rates() const { return rates_; }
  void set_failure_rates(const std::vector<double>& rates) { rates_ = rates; }

  static constexpr double kFloor = 0.1;     // weight every layout keeps
  static constexpr double kAverage = 0.02;  // default weight of the latest episode in a layout's rate

 private:
  LayoutSampling mode_;
  double average_;
  std::vector<double> rates_;
};

class VectorEnv {
 public:
  // `scenes`: the training set (an episode's layout is drawn from it by `sampling`). Not thread-safe: the
  // trainer overlaps stepping with learning on its own threads.
  VectorEnv(std::vector<std::shared_ptr<const Scene>> scenes, int num_envs, const EnvConfig& config,
            uint64_t seed, LayoutSampling sampling = LayoutSampling::kUniform,
            double sampling_average = LayoutSampler::kAverage);
  ~VectorEnv();

  // Resets every slot. Fails when a layout cannot host an episode.
  Status Reset();
  // Steps every slot with actions[i]. A slot whose episode ended is reset right away: Observation(i) is then
  // the new episode's first observation and FinalObservation(i) the last one of the ended episode.
  Status Step(const std::vector<Action>& actions);

  int size() const;
  const float* Observation(int i) const;
  const float* FinalObservation(int i) const;
  // With SetCriticPedestrians(k > 0): CriticState (core/env/critic_state.h) of the state FinalObservation(i)
  // was taken in (before any auto-reset), CriticState::Dim(k) floats; nullptr otherwise.
  void SetCriticPedestrians(int k);
  const float* FinalCriticState(int i) const;
  const StepResult& LastResult(int i) const;
  // Metrics of the episode slot i finished in the last Step, or nullptr.
  const EpisodeMetrics* Finished(int i) const;
  const NavEnv& Env(int i) const;  // the slot's current environment
  const LayoutSampler& sampler() const;

  // Failure restarts (training's `restart_failures`, docs/jobs.md): an episode that ends in a collision is, with
  // probability `p` (one draw of the slot's generator per collision; none while p is 0), followed by the same
  // episode replayed to `back_steps` (>= 1) steps before the collision (its start at the earliest), so that the policy
  // meets again the situation it failed in, from a little before. The replayed steps are not steps of Step: only
  // the restart's observation is new. A restart that ends in a collision may be restarted in turn. Episodes
  // that began as restarts do not count in the "failures" layout rates. `history_frames` (the trainer's
  // lidar_history) sets how many observations before a restart RestartPast keeps.
  void SetFailureRestarts(double p, int back_steps, int history_frames);
  // Whether slot i's current episode began as a restart (its Observation(i) is then mid-episode).
  bool Restarted(int i) const;
  // Whether the episode slot i finished in the last Step (Finished(i)) had begun as a restart.
  bool FinishedRestarted(int i) const;
  // After a restart: the observations that came before Observation(i), oldest first, up to history_frames of
  // them (fewer when the restart point is that near the episode's start); kObsDim floats each.
  const std::vector<std::vector<float>>& RestartPast(int i) const;
  long RestartedEpisodes() const;  // restarts so far (part of SaveState)

  // Episodes drawn again because they could not be set up (VectorEnv draws a new layout and seed, up to 20
  // times, when an episode's pedestrians do not fit beside the robot's start or no path joins its start and
  // goal; docs/env.md). Part of SaveState, so a resumed run counts from where its checkpoint stood.
  long RedrawnEpisodes() const;

  // Counters and generator states, for checkpoints.
  nlohmann::json SaveState() const;
  Status LoadState(const nlohmann::json& state);  // resets every slot into the episode it was in at save

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace socnav::env
