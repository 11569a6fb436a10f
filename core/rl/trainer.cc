#include "core/rl/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/base/rng.h"
#include "core/env/critic_state.h"
#include "core/env/lidar_history.h"
#include "core/env/nav_env.h"
#include "core/env/vector_env.h"
#include "core/layout/layout.h"
#include "core/rl/blas_kernels.h"
#include "core/rl/replay_buffer.h"
#include "core/rl/sac.h"

namespace socnav::rl {
namespace {

using Clock = std::chrono::steady_clock;
constexpr uint64_t kCheckpointMagic = 0x31706b63766e6373ULL;  // "scnvckp1"
constexpr uint64_t kEvalSalt = 0x6576616c5f736565ULL;

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// The part of the config a checkpoint must share with the run that resumes it.
nlohmann::json Identity(const TrainConfig& c) {
  nlohmann::json j = c.ToJson();
  for (const char* k : {"name", "env_steps", "eval_every", "eval_episodes", "eval_pedestrians", "checkpoint_every",
                        "log_every", "env_threads"})
    j.erase(k);
  j["sac"].erase("threads");
  j["sac"].erase("engine");  // both engines write and read the same checkpoint
  // Checkpoints from before the key existed carry no lidar_history: 0 is what they ran with.
  if (j["sac"].value("lidar_history", 0) == 0) j["sac"].erase("lidar_history");
  // Nor n_step: 1 is what they ran with.
  if (j["sac"].value("n_step", 1) == 1) j["sac"].erase("n_step");
  // Nor critic_pedestrians: 0.
  if (j["sac"].value("critic_pedestrians", 0) == 0) j["sac"].erase("critic_pedestrians");
  // Nor critic_norm: "none".
  if (j["sac"].value("critic_norm", "none") == "none") j["sac"].erase("critic_norm");
  // Nor critic_hidden: 0, the critics as wide as the actor (so is a critic_hidden equal to hidden).
  if (c.sac.critic_hidden == 0 || c.sac.critic_hidden == c.sac.hidden) j["sac"].erase("critic_hidden");
  // Nor mirror: 0.
  if (j["sac"].value("mirror", 0.0) == 0.0) j["sac"].erase("mirror");
  // Nor pedestrians_fit (ToJson writes it as "layout" only): "all" is what they ran with.
  // Nor layout_sampling: "uniform" is what they ran with.
  if (j.value("layout_sampling", "uniform") == "uniform") j.erase("layout_sampling");
  // Nor layout_sampling_average (ToJson writes it under "failures" only): 0.02, the only weight there was.
  if (j.value("layout_sampling_average", 0.02) == 0.02) j.erase("layout_sampling_average");
  // Nor restart_failures (ToJson writes restart_back only above 0): 0.
  if (j.value("restart_failures", 0.0) == 0.0) j.erase("restart_failures");
  return j;
}

}  // namespace

struct Trainer::Impl {
  TrainConfig config;
  JobSink* sink = nullptr;
  env::EnvConfig env_config;
  std::vector<std::shared_ptr<const env::Scene>> scenes;
  std::unique_ptr<env::VectorEnv> vec;
  std::vector<std::unique_ptr<env::NavEnv>> eval_envs;  // one per scene
  std::unique_ptr<SacAgent> agent;
  std::unique_ptr<ReplayBuffer> buffer;
  Rng act_rng, learn_rng;
  int lanes = 1, lanes_asked = 1;  // the SAC update's lanes in effect, and as last asked from the sink's cores
  long steps = 0;
  long episodes = 0;
  double wall_offset = 0;  // seconds of earlier attempts (from the checkpoint)
  Clock::time_point start = Clock::now();

  // Since the last metrics flush.
  struct Window {
    int episodes = 0, successes = 0;
    double returns = 0, lengths = 0;
    int updates = 0;
    double critic = 0, actor = 0, q = 0, entropy = 0;
    double update_s = 0, collect_s = 0;
    long steps = 0;
    Clock::time_point since = Clock::now();
  } window;
  double total_update_s = 0, total_collect_s = 0, total_eval_s = 0;
  long total_updates_run = 0, total_steps_run = 0;  // in this attempt
  double last_alpha = 0;
  std::vector<env::LidarHistory> history;  // one per environment
  std::vector<NStepAccumulator> n_step;    // one per environment: its transitions on their way to the buffer
  int obs_dim = env::kObsDim;              // a row the learner stores: the actor's observation (the env's
                                           // and the lidar history), then the critics' state
  int actor_dim = env::kObsDim;            // the actor's observation
  std::vector<float> obs;     // num_envs x obs_dim, the agent's observations
  std::vector<float> next;    // obs_dim, o' of one transition
  std::vector<float> action;  // num_envs x 2, normalised

  double WallTime() const { return wall_offset + Since(start); }

  // Slot i's current row: its actor observation, then the critics' state of its environment, copied from
  // `critic` where the caller has it (the state a step ended in, when no reset followed), else computed.
  void ComposeCurrent(int i, const float* critic = nullptr) {
    float* o = &obs[static_cast<size_t>(i) * obs_dim];
    history[i].Compose(vec->Observation(i), o);
    if (critic) {
      std::copy(critic, critic + (obs_dim - actor_dim), o + actor_dim);
    } else {
      env::CriticState::Write(vec->Env(i), config.sac.critic_pedestrians, o + actor_dim);
    }
  }

  // Slot i's lidar history at the start of its current episode: a failure restart begins mid-episode, with the
  // frames the episode had there (the observations VectorEnv replayed through).
  void StartHistory(int i) {
    if (vec->Restarted(i)) {
      history[i].StartMidEpisode(vec->RestartPast(i), vec->Observation(i));
    } else {
      history[i].Start(vec->Observation(i));
    }
  }

  void Log(const std::string& line) {
    if (sink) sink->Log(line);
  }

  void Flush() {
    if (!sink) return;
    nlohmann::json batch = nlohmann::json::array();
    const double wt = WallTime();
    auto point = [&](const char* series, double value) {
      if (std::isfinite(value)) batch.push_back({{"series", series}, {"step", steps}, {"value", value}, {"wall_time", wt}});
    };
    Window& w = window;
    if (w.episodes > 0) {
      point("train/return", w.returns / w.episodes);
      point("train/success", static_cast<double>(w.successes) / w.episodes);
      point("train/episode_length", w.lengths / w.episodes);
    }
    if (w.updates > 0) {
      point("loss/critic", w.critic / w.updates);
      point("loss/actor", w.actor / w.updates);
      point("train/q", w.q / w.updates);
      point("train/entropy", w.entropy / w.updates);
      point("alpha", last_alpha);
      point("perf/update_ms", 1000.0 * w.update_s / w.updates);
    }
    const double dt = Since(w.since);
    if (dt > 0 && w.steps > 0) {
      point("perf/env_steps_per_s", w.steps / dt);
      point("perf/updates_per_s", w.updates / dt);
    }
    if (vec->sampler().mode() == env::LayoutSampling::kFailures) {
      // What the layout draws follow: each layout's recent failure rate.
      const auto& rates = vec->sampler().failure_rates();
      for (size_t k = 0; k < rates.size() && k < config.layouts.size(); ++k) {
        point(("train/failure_rate/" + config.layouts[k]).c_str(), rates[k]);
      }
    }
    if (!batch.empty()) {
      if (Status s = sink->Metrics(batch); !s.ok()) Log("metrics not delivered: " + s.message());
    }
    char line[200];
    std::snprintf(line, sizeof(line), "step %ld/%ld, return %.3f, success %.2f, alpha %.4f, %.1f steps/s", steps,
                  config.env_steps, w.episodes ? w.returns / w.episodes : 0.0,
                  w.episodes ? static_cast<double>(w.successes) / w.episodes : 0.0, last_alpha,
                  dt > 0 ? w.steps / dt : 0.0);
    sink->Progress(static_cast<double>(steps) / config.env_steps, line);
    w = Window();
  }

  void Collect() {
    const int n = vec->size(), d = obs_dim;
    if (steps < config.sac.warmup_steps) {
      for (auto& a : action) a = static_cast<float>(act_rng.Uniform(-1.0, 1.0));
    } else {
      agent->ActStochastic(obs.data(), n, act_rng, action.data());
    }
    std::vector<env::Action> env_actions(n);
    for (int i = 0; i < n; ++i) {
      auto a = agent->ToEnvAction(&action[i * kActDim]);
      env_actions[i] = {a[0], a[1]};
    }
    if (Status s = vec->Step(env_actions); !s.ok()) throw std::runtime_error("environment step: " + s.message());
    for (int i = 0; i < n; ++i) {
      const env::StepResult& r = vec->LastResult(i);
      float* o = &obs[static_cast<size_t>(i) * d];
      history[i].Advance(o);  // o starts with the env's observation at which the action was taken
      history[i].Compose(vec->FinalObservation(i), next.data());
      const float* final_critic = vec->FinalCriticState(i);  // nullptr without sac.critic_pedestrians
      if (final_critic) std::copy(final_critic, final_critic + (obs_dim - actor_dim), next.data() + actor_dim);
      const env::EpisodeMetrics* finished = vec->Finished(i);
      n_step[i].Push(o, &action[i * kActDim], static_cast<float>(r.reward), next.data(), r.terminated,
                     finished != nullptr, buffer.get());
      if (const env::EpisodeMetrics* m = finished) {
        if (!vec->FinishedRestarted(i)) {  // the training curves follow the episodes as drawn
          ++episodes;
          ++window.episodes;
          window.returns += m->episode_return;
          window.lengths += m->steps;
          window.successes += m->outcome == env::Outcome::kSuccess;
        }
        StartHistory(i);
      }
      ComposeCurrent(i, finished ? nullptr : final_critic);
    }
    steps += n;
    window.steps += n;
    total_steps_run += n;
  }

  // sac.mirror: each row of the batch, with that probability (one learn_rng draw a row), becomes its mirror
  // image: o and o' reflected with the critics' state, the angular velocity (action 1, symmetric in
  // [-w_max, w_max]) negated.
  void Mirror(Batch* b) {
    const size_t d = static_cast<size_t>(obs_dim);
    for (int r = 0; r < b->size; ++r) {
      if (learn_rng.Uniform() >= config.sac.mirror) continue;
      for (float* o : {&b->obs[r * d], &b->next_obs[r * d]}) {
        env::MirrorAgentObservation(o, config.sac.lidar_history);
        env::CriticState::Mirror(o + actor_dim, config.sac.critic_pedestrians);
      }
      b->action[static_cast<size_t>(r) * kActDim + 1] = -b->action[static_cast<size_t>(r) * kActDim + 1];
    }
  }

  void Learn() {
    if (steps < config.sac.warmup_steps || buffer->size() < config.sac.batch_size) return;
    const long target =
        static_cast<long>(std::floor(config.sac.updates_per_step * static_cast<double>(steps - config.sac.warmup_steps) + 1e-9));
    Batch batch;
    while (agent->updates() < target) {
      auto t0 = Clock::now();
      buffer->Sample(config.sac.batch_size, learn_rng, &batch);
      if (config.sac.mirror > 0.0) Mirror(&batch);
      UpdateStats st = agent->Update(batch, learn_rng);
      const double dt = Since(t0);
      window.update_s += dt;
      total_update_s += dt;
      ++window.updates;
      ++total_updates_run;
      window.critic += st.critic_loss;
      window.actor += st.actor_loss;
      window.q += st.q_mean;
      window.entropy += st.entropy;
      last_alpha = st.alpha;
    }
  }
};

Trainer::Trainer() : impl_(std::make_unique<Impl>()) {}
Trainer::~Trainer() = default;

Result<std::unique_ptr<Trainer>> Trainer::Create(const TrainConfig& config, JobSink* sink) {
  if (Status s = config.sac.Validate(); !s.ok()) return s.Context("sac");
  std::unique_ptr<Trainer> t(new Trainer());
  Impl& m = *t->impl_;
  m.config = config;
  m.sink = sink;
  auto env_config = env::EnvConfig::FromJson(config.env);
  if (!env_config.ok()) return env_config.status().Context("env");
  m.env_config = *env_config;
  if (config.pedestrians_min >= 0) {
    m.env_config.pedestrians_min = config.pedestrians_min;
    m.env_config.pedestrians_max = config.pedestrians_max;
    m.env_config.pedestrians_up_to_layout = config.pedestrians_fit == "layout";
  }
  if (Status s = m.env_config.Validate(); !s.ok()) return s.Context("env");
  // Layout names, with the paper's training sets expanded (T1 = WALLS-A+B+F, ...).
  std::vector<std::string> names;
  for (const std::string& n : config.layouts) {
    std::vector<std::string> set = layout::TrainingSet(n);
    if (set.empty()) set = {n};
    names.insert(names.end(), set.begin(), set.end());
  }
  for (size_t i = 0; i < names.size(); ++i) {
    auto lay = layout::LoadNamed(names[i]);
    if (!lay.ok()) return lay.status().Context("layouts[" + std::to_string(i) + "]");
    auto scene = env::BuildScene(*lay, m.env_config);
    if (!scene.ok()) return scene.status().Context("layouts[" + std::to_string(i) + "]");
    m.scenes.push_back(*scene);
    m.eval_envs.push_back(std::make_unique<env::NavEnv>(*scene, m.env_config));
  }
  env::LayoutSampling sampling = env::LayoutSampling::kUniform;
  env::ParseLayoutSampling(config.layout_sampling, &sampling);  // validated by TrainConfig::FromJson
  m.vec = std::make_unique<env::VectorEnv>(m.scenes, config.num_envs, m.env_config, config.seed, sampling,
                                           config.layout_sampling_average);
  if (Status s = m.vec->Reset(); !s.ok()) return s;
  if (config.restart_failures > 0.0) {
    m.vec->SetFailureRestarts(config.restart_failures,
                              std::max(1, static_cast<int>(std::lround(config.restart_back / m.env_config.dt))),
                              config.sac.lidar_history);
  }

  m.actor_dim = env::LidarHistory::Dim(config.sac.lidar_history);
  m.vec->SetCriticPedestrians(config.sac.critic_pedestrians);
  m.obs_dim = m.actor_dim + env::CriticState::Dim(config.sac.critic_pedestrians);
  NetSpec spec;
  spec.obs_dim = m.obs_dim;
  spec.critic_state = m.obs_dim - m.actor_dim;
  spec.lidar_history = config.sac.lidar_history;
  spec.lidar_offset = env::kLidarOffset;
  spec.lidar_beams = env::kLidarBeams;
  spec.lidar_range = m.env_config.lidar.range_max;
  spec.action_low = {m.env_config.robot.v_min, -m.env_config.robot.w_max};
  spec.action_high = {m.env_config.robot.v_max, m.env_config.robot.w_max};
  SetTorchThreads(config.sac.threads);
  m.agent = std::make_unique<SacAgent>(config.sac, spec, DeriveSeed(config.seed, 1000));
  m.buffer = std::make_unique<ReplayBuffer>(config.sac.buffer_size, m.obs_dim, kActDim);
  m.act_rng.Seed(DeriveSeed(config.seed, 1001));
  m.learn_rng.Seed(DeriveSeed(config.seed, 1002));
  m.last_alpha = m.agent->alpha();
  m.obs.resize(static_cast<size_t>(config.num_envs) * m.obs_dim);
  m.next.resize(m.obs_dim);
  for (int i = 0; i < config.num_envs; ++i) {
    m.n_step.emplace_back(config.sac.n_step, config.sac.gamma, m.obs_dim, kActDim);
    m.history.emplace_back(config.sac.lidar_history);
    m.history[i].Start(m.vec->Observation(i));
    m.ComposeCurrent(i);
  }
  m.action.resize(static_cast<size_t>(config.num_envs) * kActDim);
  return t;
}

std::string Trainer::CheckpointPath() const {
  return (impl_->sink ? impl_->sink->WorkDir() : std::string(".")) + "/checkpoint";
}

long Trainer::env_steps() const { return impl_->steps; }
long Trainer::updates() const { return impl_->agent->updates(); }

Status Trainer::Run(long stop_at_steps) {
  Impl& m = *impl_;
  const long target = stop_at_steps >= 0 ? std::min(stop_at_steps, m.config.env_steps) : m.config.env_steps;
  m.start = Clock::now();
  m.window = Impl::Window();
  try {
    while (m.steps < target) {
      if (m.sink && m.sink->StopRequested()) {
        m.Flush();
        if (Status s = SaveCheckpoint(CheckpointPath()); !s.ok()) return s;
        return Status::Error("stopped at step " + std::to_string(m.steps) + " (checkpoint written)");
      }
      const long before = m.steps;
      auto t0 = Clock::now();
      m.Collect();
      const double dt = Since(t0);
      m.window.collect_s += dt;
      m.total_collect_s += dt;
      if (m.sink) {
        // Two lanes (the critics side by side) while the sink grants two cores and torch keeps to one thread;
        // the weights are the same either way.
        // (The torch engine has one lane whatever is asked: then nothing changes and nothing is logged.)
        const int cpus = m.sink->Cpus();
        const int want = cpus >= 2 && m.config.sac.threads == 1 ? 2 : 1;
        if (want != m.lanes_asked) {
          m.lanes_asked = want;
          const int got = m.agent->SetLanes(want);
          if (got != m.lanes) {
            m.lanes = got;
            m.Log("SAC update on " + std::to_string(m.lanes) + (m.lanes == 1 ? " lane" : " lanes") +
                  " (cores granted: " + std::to_string(cpus) + ")");
          }
        }
      }
      m.Learn();
      auto crossed = [&](long every) { return every > 0 && before / every != m.steps / every; };
      if (crossed(m.config.log_every)) m.Flush();
      if (crossed(m.config.eval_every) && m.config.eval_episodes > 0) {
        auto t1 = Clock::now();
        nlohmann::json e = Evaluate();
        m.total_eval_s += Since(t1);
        if (m.sink) {
          const double wt = m.WallTime();
          nlohmann::json batch = nlohmann::json::array();
          for (auto [series, key] : {std::pair{"eval/success_rate", "success_rate"}, std::pair{"eval/return", "return"},
                                     std::pair{"eval/collision_rate", "collision_rate"},
                                     std::pair{"eval/timeout_rate", "timeout_rate"}}) {
            batch.push_back({{"series", series}, {"step", m.steps}, {"value", e[key]}, {"wall_time", wt}});
          }
          if (Status s = m.sink->Metrics(batch); !s.ok()) m.Log("metrics not delivered: " + s.message());
          char line[160];
          std::snprintf(line, sizeof(line), "eval at step %ld: success %.2f, return %.3f, collisions %.2f, timeouts %.2f",
                        m.steps, e["success_rate"].get<double>(), e["return"].get<double>(),
                        e["collision_rate"].get<double>(), e["timeout_rate"].get<double>());
          m.Log(line);
        }
      }
      if (crossed(m.config.checkpoint_every) && m.sink) {
        if (Status s = SaveCheckpoint(CheckpointPath()); !s.ok()) return s;
      }
    }
  } catch (const std::exception& e) {
    return Status::Error(std::string("training failed at step ") + std::to_string(m.steps) + ": " + e.what());
  }
  if (m.window.steps > 0) m.Flush();
  return Status::Ok();
}

nlohmann::json Trainer::Evaluate() {
  Impl& m = *impl_;
  int successes = 0, collisions = 0, timeouts = 0;
  double returns = 0;
  const int n = m.config.eval_episodes;
  float a[kActDim];
  env::LidarHistory history(m.config.sac.lidar_history);
  std::vector<float> o(m.obs_dim);  // the critics' part stays zero: the actor does not read it
  for (int k = 0; k < n; ++k) {
    env::NavEnv& e = *m.eval_envs[k % m.eval_envs.size()];
    if (Status s = e.Reset(DeriveSeed(m.config.seed ^ kEvalSalt, static_cast<uint64_t>(k)), m.config.eval_pedestrians);
        !s.ok()) {
      m.Log("evaluation episode " + std::to_string(k) + ": " + s.message());
      continue;
    }
    history.Start(e.Observation());
    while (!e.Done()) {
      history.Compose(e.Observation(), o.data());
      history.Advance(e.Observation());
      m.agent->ActDeterministic(o.data(), 1, a);
      auto act = m.agent->ToEnvAction(a);
      e.Step({act[0], act[1]});
    }
    const env::EpisodeMetrics& em = e.Metrics();
    returns += em.episode_return;
    successes += em.outcome == env::Outcome::kSuccess;
    collisions += env::IsCollision(em.outcome);
    timeouts += em.outcome == env::Outcome::kTimeout;
  }
  const double dn = std::max(n, 1);
  return {{"episodes", n},
          {"success_rate", successes / dn},
          {"return", returns / dn},
          {"collision_rate", collisions / dn},
          {"timeout_rate", timeouts / dn}};
}

Status Trainer::SaveCheckpoint(const std::string& path) {
  Impl& m = *impl_;
  const Rng::State a = m.act_rng.GetState(), l = m.learn_rng.GetState();
  nlohmann::json state = {{"format", "socnav-checkpoint/1"},
                          {"identity", Identity(m.config)},
                          {"steps", m.steps},
                          {"episodes", m.episodes},
                          {"wall_time", m.WallTime()},
                          {"act_rng", {a.s[0], a.s[1], a.s[2], a.s[3]}},
                          {"learn_rng", {l.s[0], l.s[1], l.s[2], l.s[3]}},
                          {"vector_env", m.vec->SaveState()}};
  if (m.config.sac.lidar_history > 0) {
    nlohmann::json past = nlohmann::json::array();
    for (const env::LidarHistory& h : m.history) past.push_back(h.SaveState());
    state["lidar_history"] = past;
  }
  if (m.config.sac.n_step > 1) {
    nlohmann::json pending = nlohmann::json::array();
    for (const NStepAccumulator& q : m.n_step) pending.push_back(q.SaveState());
    state["n_step_pending"] = pending;
  }
  const std::string header = state.dump();
  const std::string tmp = path + ".tmp";
  {
    std::ofstream os(tmp, std::ios::binary | std::ios::trunc);
    if (!os) return Status::Error("checkpoint: cannot write " + tmp);
    const uint64_t len = header.size();
    os.write(reinterpret_cast<const char*>(&kCheckpointMagic), sizeof(kCheckpointMagic));
    os.write(reinterpret_cast<const char*>(&len), sizeof(len));
    os.write(header.data(), static_cast<std::streamsize>(len));
    if (Status s = m.agent->Save(os); !s.ok()) return s.Context("checkpoint");
    if (Status s = m.buffer->Save(os); !s.ok()) return s.Context("checkpoint");
    os.flush();
    if (!os) return Status::Error("checkpoint: write failed (disk full?) " + tmp);
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) return Status::Error("checkpoint: rename " + tmp + " -> " + path + ": " + ec.message());
  m.Log("checkpoint at step " + std::to_string(m.steps) + " -> " + path);
  return Status::Ok();
}

Status Trainer::LoadCheckpoint(const std::string& path) {
  Impl& m = *impl_;
  std::ifstream is(path, std::ios::binary);
  if (!is) return Status::Error("checkpoint: cannot open " + path);
  uint64_t magic = 0, len = 0;
  if (!is.read(reinterpret_cast<char*>(&magic), sizeof(magic)) || magic != kCheckpointMagic ||
      !is.read(reinterpret_cast<char*>(&len), sizeof(len)) || len > (uint64_t{1} << 32)) {
    return Status::Error("checkpoint: " + path + " is not a socnav checkpoint");
  }
  std::string header(len, '\0');
  if (!is.read(header.data(), static_cast<std::streamsize>(len))) return Status::Error("checkpoint: truncated " + path);
  try {
    nlohmann::json state = nlohmann::json::parse(header);
    if (state.at("identity") != Identity(m.config)) {
      return Status::Error("checkpoint: " + path + " was written by a run with a different config: " +
                           state.at("identity").dump());
    }
    if (Status s = m.agent->Load(is); !s.ok()) return s.Context("checkpoint " + path);
    if (Status s = m.buffer->Load(is); !s.ok()) return s.Context("checkpoint " + path);
    if (Status s = m.vec->LoadState(state.at("vector_env")); !s.ok()) return s.Context("checkpoint " + path);
    // The agent's observations follow from the restored environments and their lidar histories.
    const int n = m.vec->size();
    for (int i = 0; i < n; ++i) {
      m.history[i].Start(m.vec->Observation(i));
      if (m.config.sac.lidar_history > 0) {
        if (Status s = m.history[i].LoadState(state.at("lidar_history").at(i)); !s.ok()) {
          return s.Context("checkpoint " + path);
        }
      }
      m.ComposeCurrent(i);
      if (m.config.sac.n_step > 1) {
        if (Status s = m.n_step[i].LoadState(state.at("n_step_pending").at(i)); !s.ok()) {
          return s.Context("checkpoint " + path);
        }
      }
    }
    Rng::State a, l;
    for (int k = 0; k < 4; ++k) {
      a.s[k] = state.at("act_rng")[k].get<uint64_t>();
      l.s[k] = state.at("learn_rng")[k].get<uint64_t>();
    }
    m.act_rng.SetState(a);
    m.learn_rng.SetState(l);
    m.steps = state.at("steps").get<long>();
    m.episodes = state.at("episodes").get<long>();
    m.wall_offset = state.at("wall_time").get<double>();
    m.last_alpha = m.agent->alpha();
  } catch (const std::exception& e) {
    return Status::Error("checkpoint: " + path + ": " + e.what());
  }
  m.Log("resumed from " + path + " at step " + std::to_string(m.steps));
  return Status::Ok();
}

Status Trainer::Export(const std::string& dir) {
  Impl& m = *impl_;
  nlohmann::json info = {{"name", m.config.name},
                         {"seed", m.config.seed},
                         {"env_steps", m.steps},
                         {"updates", m.agent->updates()},
                         {"layouts", m.config.layouts},
                         {"sac", m.config.ToJson()["sac"]},
                         {"env", m.env_config.ToJson()}};
  const std::string json_path = dir + "/policy.json";
  {
    std::ofstream os(json_path + ".tmp");
    os << m.agent->ExportPolicyJson(info).dump();
    if (!os) return Status::Error("export: cannot write " + json_path);
  }
  std::filesystem::rename(json_path + ".tmp", json_path);
  if (Status s = m.agent->ExportTorchScript(dir + "/policy.pt"); !s.ok()) return s;
  return m.agent->SaveActorWeights(dir + "/policy_weights.pt");
}

std::vector<float> Trainer::FlatParameters() const {
  std::vector<float> out;
  for (const char* net : {"actor", "q1", "q2", "q1_target", "q2_target", "log_alpha"}) {
    for (const auto& p : impl_->agent->Parameters(net)) out.insert(out.end(), p.begin(), p.end());
  }
  return out;
}

nlohmann::json Trainer::PerfSummary() const {
  const Impl& m = *impl_;
  const double wall = Since(m.start);
  return {{"env_steps", m.total_steps_run},
          {"updates", m.total_updates_run},
          {"wall_s", wall},
          {"update_s", m.total_update_s},
          {"collect_s", m.total_collect_s},
          {"eval_s", m.total_eval_s},
          {"update_ms", m.total_updates_run ? 1000.0 * m.total_update_s / m.total_updates_run : 0.0},
          {"updates_per_s", wall > 0 ? m.total_updates_run / wall : 0.0},
          {"env_steps_per_s", wall > 0 ? m.total_steps_run / wall : 0.0},
          {"collect_us_per_vector_step",
           m.total_steps_run ? 1e6 * m.total_collect_s / (m.total_steps_run / m.config.num_envs) : 0.0},
          {"wall_s_per_100k_steps", m.total_steps_run ? wall * 100000.0 / m.total_steps_run : 0.0},
          {"redrawn_episodes", m.vec ? m.vec->RedrawnEpisodes() : 0},
          {"restarted_episodes", m.vec ? m.vec->RestartedEpisodes() : 0},
          {"blas_core", BlasCore()}};
}

}  // namespace socnav::rl
