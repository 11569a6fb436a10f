#include "core/env/vector_env.h"

#include <algorithm>
#include <cassert>
#include <cstring>

#include "core/env/critic_state.h"

namespace socnav::env {

bool ParseLayoutSampling(const std::string& name, LayoutSampling* out) {
  if (name == "uniform") *out = LayoutSampling::kUniform;
  else if (name == "failures") *out = LayoutSampling::kFailures;
  else return false;
  return true;
}

LayoutSampler::LayoutSampler(int layouts, LayoutSampling mode, double average)
    : mode_(mode), average_(average), rates_(layouts, 1.0) {
  assert(average > 0.0 && average <= 1.0);
}

int LayoutSampler::Draw(Rng& rng) const {
  const int n = static_cast<int>(rates_.size());
  if (mode_ == LayoutSampling::kUniform) return static_cast<int>(rng.Index(n));
  double total = 0.0;
  for (double r : rates_) total += kFloor + r;
  double u = rng.Uniform() * total;
  for (int k = 0; k < n - 1; ++k) {
    u -= kFloor + rates_[k];
    if (u < 0.0) return k;
  }
  return n - 1;
}

void LayoutSampler::Record(int layout, bool success) {
  if (mode_ == LayoutSampling::kUniform) return;
  rates_[layout] += average_ * ((success ? 0.0 : 1.0) - rates_[layout]);
}

struct VectorEnv::Impl {
  struct Slot {
    Rng rng;
    std::vector<std::unique_ptr<NavEnv>> envs;  // one per scene of the set
    int current = 0;
    uint64_t episode_seed = 0;
    std::vector<Action> actions;  // since the episode began: the state is (seed, actions), replayable
    std::vector<float> final_obs;
    std::vector<float> final_critic;  // CriticState, when critic_pedestrians > 0
    StepResult last;
    EpisodeMetrics finished;
    bool has_finished = false;
    bool restarted = false;           // the current episode began as a failure restart
    bool finished_restarted = false;  // the one that finished in the last Step had
    std::vector<std::vector<float>> restart_past;  // observations before a restart's first, oldest first
  };
  std::vector<Slot> slots;
  uint64_t seed = 0;
  int critic_pedestrians = 0;
  LayoutSampler sampler{1, LayoutSampling::kUniform};

  // A new episode: layout and seed drawn from the slot's generator. An episode that cannot be set up (its
  // pedestrians do not fit beside the robot's start, no start and goal with a path) is drawn again, up to
  // kEpisodeSetupDraws times; an episode that can is the first draw, as it always was.
  Status Begin(Slot& s) {
    Status last;
    for (int attempt = 0; attempt < kEpisodeSetupDraws; ++attempt) {
      s.current = sampler.Draw(s.rng);
      s.episode_seed = s.rng.Next();
      s.actions.clear();
      last = s.envs[s.current]->Reset(s.episode_seed);
      if (last.ok()) return last;
      ++redrawn;
    }
    return last.Context("no episode in " + std::to_string(kEpisodeSetupDraws) + " draws");
  }
  long redrawn = 0;  // episodes drawn again because they could not be set up

  double restart_p = 0.0;
  int restart_back = 0;  // steps
  int restart_frames = 0;
  long restarts = 0;

  // Puts slot s back into its episode (same layout and seed) after its first `steps` actions, keeping the last
  // restart_frames observations before that point: the state is (seed, actions). For failure restarts and
  // LoadState.
  Status Replay(Slot& s, size_t steps) {
    NavEnv& env = *s.envs[s.current];
    if (Status r = env.Reset(s.episode_seed); !r.ok()) return r.Context("replaying an episode");
    s.actions.resize(std::min(steps, s.actions.size()));
    s.restart_past.clear();
    const size_t keep_from = s.actions.size() > static_cast<size_t>(restart_frames)
                                 ? s.actions.size() - static_cast<size_t>(restart_frames) : 0;
    for (size_t t = 0; t < s.actions.size(); ++t) {
      if (t >= keep_from) s.restart_past.emplace_back(env.Observation(), env.Observation() + kObsDim);
      if (env.Done()) return Status::Error("replaying an episode: it ended before its recorded actions did");
      env.Step(s.actions[t]);  // not s.last: that stays the result of the step that ended the episode
    }
    return Status::Ok();
  }

  // After an episode of slot s ended: a failure restart, or a new episode.
  Status Next(Slot& s) {
    if (restart_p > 0.0 && IsCollision(s.finished.outcome) && s.rng.Uniform() < restart_p) {
      const size_t n = s.actions.size();
      const size_t back = static_cast<size_t>(restart_back);
      if (Status r = Replay(s, n > back ? n - back : 0); !r.ok()) return r;
      s.restarted = true;
      ++restarts;
      return Status::Ok();
    }
    s.restarted = false;
    s.restart_past.clear();
    return Begin(s);
  }
};

VectorEnv::VectorEnv(std::vector<std::shared_ptr<const Scene>> scenes, int num_envs, const EnvConfig& config,
                     uint64_t seed, LayoutSampling sampling, double sampling_average)
    : impl_(std::make_unique<Impl>()) {
  assert(!scenes.empty() && num_envs > 0);
  impl_->seed = seed;
  impl_->sampler = LayoutSampler(static_cast<int>(scenes.size()), sampling, sampling_average);
  impl_->slots.resize(num_envs);
  for (int i = 0; i < num_envs; ++i) {
    auto& slot = impl_->slots[i];
    slot.rng.Seed(DeriveSeed(seed, static_cast<uint64_t>(i)));
    for (const auto& scene : scenes) slot.envs.push_back(std::make_unique<NavEnv>(scene, config));
    slot.final_obs.assign(kObsDim, 0.0f);
  }
}

VectorEnv::~VectorEnv() = default;

long VectorEnv::RedrawnEpisodes() const { return impl_->redrawn; }

void VectorEnv::SetFailureRestarts(double p, int back_steps, int history_frames) {
  assert(p >= 0.0 && p <= 1.0 && back_steps >= 1 && history_frames >= 0);
  impl_->restart_p = p;
  impl_->restart_back = back_steps;
  impl_->restart_frames = history_frames;
}
bool VectorEnv::Restarted(int i) const { return impl_->slots[i].restarted; }
bool VectorEnv::FinishedRestarted(int i) const { return impl_->slots[i].finished_restarted; }
const std::vector<std::vector<float>>& VectorEnv::RestartPast(int i) const { return impl_->slots[i].restart_past; }
long VectorEnv::RestartedEpisodes() const { return impl_->restarts; }

Status VectorEnv::Reset() {
  for (int i = 0; i < size(); ++i) {
    auto& s = impl_->slots[i];
    s.rng.Seed(DeriveSeed(impl_->seed, static_cast<uint64_t>(i)));
    s.has_finished = false;
    s.restarted = s.finished_restarted = false;
    s.restart_past.clear();
    if (Status st = impl_->Begin(s); !st.ok()) return st;
  }
  return Status::Ok();
}

Status VectorEnv::Step(const std::vector<Action>& actions) {
  assert(static_cast<int>(actions.size()) == size());
  for (int i = 0; i < size(); ++i) {
    auto& s = impl_->slots[i];
    NavEnv& env = *s.envs[s.current];
    s.last = env.Step(actions[i]);
    s.actions.push_back(actions[i]);
    std::memcpy(s.final_obs.data(), env.Observation(), sizeof(float) * kObsDim);
    if (impl_->critic_pedestrians > 0) CriticState::Write(env, impl_->critic_pedestrians, s.final_critic.data());
    s.has_finished = env.Done();
    if (s.has_finished) {
      s.finished = env.Metrics();
      s.finished_restarted = s.restarted;
      if (!s.restarted) impl_->sampler.Record(s.current, s.finished.outcome == Outcome::kSuccess);
      if (Status st = impl_->Next(s); !st.ok()) return st;
    }
  }
  return Status::Ok();
}

int VectorEnv::size() const { return static_cast<int>(impl_->slots.size()); }
const float* VectorEnv::Observation(int i) const {
  const auto& s = impl_->slots[i];
  return s.envs[s.current]->Observation();
}
const float* VectorEnv::FinalObservation(int i) const { return impl_->slots[i].final_obs.data(); }
void VectorEnv::SetCriticPedestrians(int k) {
  impl_->critic_pedestrians = std::max(k, 0);
  for (auto& s : impl_->slots) s.final_critic.assign(CriticState::Dim(impl_->critic_pedestrians), 0.0f);
}
const float* VectorEnv::FinalCriticState(int i) const {
  return impl_->critic_pedestrians > 0 ? impl_->slots[i].final_critic.data() : nullptr;
}
const StepResult& VectorEnv::LastResult(int i) const { return impl_->slots[i].last; }
const EpisodeMetrics* VectorEnv::Finished(int i) const {
  const auto& s = impl_->slots[i];
  return s.has_finished ? &s.finished : nullptr;
}
const NavEnv& VectorEnv::Env(int i) const {
  const auto& s = impl_->slots[i];
  return *s.envs[s.current];
}

nlohmann::json VectorEnv::SaveState() const {
  nlohmann::json slots = nlohmann::json::array();
  for (const auto& s : impl_->slots) {
    // The generator as it was right after drawing this episode: replaying Begin is not needed, only the env.
    const Rng::State st = s.rng.GetState();
    nlohmann::json actions = nlohmann::json::array();
    for (const Action& a : s.actions) actions.push_back({a.v, a.w});
    slots.push_back({{"rng", {st.s[0], st.s[1], st.s[2], st.s[3]}},
                     {"scene", s.current},
                     {"episode_seed", s.episode_seed},
                     {"actions", std::move(actions)}});
    if (s.restarted) slots.back()["restarted"] = true;
  }
  nlohmann::json state = {{"seed", impl_->seed}, {"slots", std::move(slots)}, {"redrawn", impl_->redrawn}};
  if (impl_->restart_p > 0.0) state["restarts"] = impl_->restarts;
  if (impl_->sampler.mode() == LayoutSampling::kFailures) state["failure_rates"] = impl_->sampler.failure_rates();
  return state;
}

const LayoutSampler& VectorEnv::sampler() const { return impl_->sampler; }

Status VectorEnv::LoadState(const nlohmann::json& state) {
  try {
    const auto& slots = state.at("slots");
    if (!slots.is_array() || static_cast<int>(slots.size()) != size()) {
      return Status::Error("vector env state: " + std::to_string(slots.size()) + " slots, expected " +
                           std::to_string(size()));
    }
    impl_->seed = state.at("seed").get<uint64_t>();
    // States from before the count was kept carry none: the count starts again there.
    impl_->redrawn = state.contains("redrawn") ? state["redrawn"].get<long>() : 0;
    impl_->restarts = state.value("restarts", 0L);
    if (impl_->sampler.mode() == LayoutSampling::kFailures) {
      const auto rates = state.at("failure_rates").get<std::vector<double>>();
      if (rates.size() != impl_->sampler.failure_rates().size()) {
        return Status::Error("vector env state: " + std::to_string(rates.size()) + " failure rates, expected " +
                             std::to_string(impl_->sampler.failure_rates().size()));
      }
      impl_->sampler.set_failure_rates(rates);
    }
    for (int i = 0; i < size(); ++i) {
      auto& s = impl_->slots[i];
      const auto& j = slots[i];
      Rng::State st;
      for (int k = 0; k < 4; ++k) st.s[k] = j.at("rng")[k].get<uint64_t>();
      s.current = j.at("scene").get<int>();
      if (s.current < 0 || s.current >= static_cast<int>(s.envs.size())) return Status::Error("vector env state: bad scene");
      s.episode_seed = j.at("episode_seed").get<uint64_t>();
      s.actions.clear();
      for (const auto& a : j.at("actions")) s.actions.push_back({a[0].get<double>(), a[1].get<double>()});
      if (Status r = impl_->Replay(s, s.actions.size()); !r.ok()) return r.Context("vector env state");
      s.rng.SetState(st);
      s.has_finished = s.finished_restarted = false;
      s.restarted = j.value("restarted", false);
      s.restart_past.clear();
    }
  } catch (const std::exception& e) {
    return Status::Error(std::string("vector env state: ") + e.what());
  }
  return Status::Ok();
}

}  // namespace socnav::env
