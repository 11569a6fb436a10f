#include "core/rl/sac.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "core/rl/sac_fused.h"

namespace socnav::rl {
namespace {

// A tiny SAC: obs_dim 3 (lidar slice [1, 2)), one hidden layer of 2, MLP head without near features.
SacConfig TinyConfig() {
  SacConfig c;
  c.lidar_near = 0.0;
  c.hidden = 2;
  c.hidden_layers = 1;
  c.batch_size = 3;
  c.buffer_size = 10;
  c.gamma = 0.9;
  c.tau = 0.5;
  c.target_entropy = -2.0;
  c.init_alpha = 0.5;
  c.log_std_min = -2.0;
  c.log_std_max = 1.0;
  return c;
}

NetSpec TinySpec() {
  NetSpec s;
  s.obs_dim = 3;
  s.lidar_offset = 1;
  s.lidar_beams = 1;
  s.action_low = {-0.2, -0.5};
  s.action_high = {1.0, 0.5};
  return s;
}

// Reference math in double, written from the formulas in sac.h, independent of torch.
struct Dense {
  int in, out;
  std::vector<double> w, b;
  std::vector<double> operator()(const std::vector<double>& x, bool relu) const {
    std::vector<double> y(out);
    for (int o = 0; o < out; ++o) {
      double acc = b[o];
      for (int i = 0; i < in; ++i) acc += w[o * in + i] * x[i];
      y[o] = relu ? std::max(acc, 0.0) : acc;
    }
    return y;
  }
};

// Deterministic "hand-picked" weights: small, of both signs, no two alike.
std::vector<float> Pattern(int n, int salt) {
  std::vector<float> v(n);
  for (int i = 0; i < n; ++i) v[i] = 0.1f * static_cast<float>(((i + 1) * 7 + salt * 3) % 11 - 5);
  return v;
}

Dense ToDense(const std::vector<float>& w, const std::vector<float>& b) {
  Dense d{static_cast<int>(w.size() / b.size()), static_cast<int>(b.size()), {}, {}};
  d.w.assign(w.begin(), w.end());
  d.b.assign(b.begin(), b.end());
  return d;
}

struct RefActor {
  Dense trunk, mean, log_std;
  double lo, hi;
  // Returns (a, logp) for eps.
  std::pair<std::vector<double>, double> Sample(const std::vector<double>& o, const std::vector<double>& eps) const {
    auto h = trunk(o, true);
    auto m = mean(h, false);
    auto l = log_std(h, false);
    std::vector<double> a(2);
    double logp = 0;
    for (int i = 0; i < 2; ++i) {
      const double ls = lo + 0.5 * (hi - lo) * (std::tanh(l[i]) + 1.0);
      const double u = m[i] + std::exp(ls) * eps[i];
      a[i] = std::tanh(u);
      logp += -0.5 * eps[i] * eps[i] - ls - 0.5 * std::log(2 * M_PI) - std::log(1.0 - a[i] * a[i]);
    }
    return {a, logp};
  }
};

struct RefCritic {
  Dense trunk, out;
  double operator()(const std::vector<double>& o, const std::vector<double>& a) const {
    std::vector<double> x = o;
    x.insert(x.end(), a.begin(), a.end());
    return out(trunk(x, true), false)[0];
  }
};

class SacLossTest : public ::testing::Test {
 protected:
  void SetUp() override {
    agent = std::make_unique<SacAgent>(TinyConfig(), TinySpec(), 1);
    // Registration order: actor trunk.0 (w, b), mean (w, b), log_std (w, b); critic trunk.0 (w, b), out (w, b).
    std::vector<std::vector<float>> actor = {Pattern(6, 1), Pattern(2, 2), Pattern(4, 3), Pattern(2, 4),
                                             Pattern(4, 5), Pattern(2, 6)};
    agent->SetParameters("actor", actor);
    ref_actor = {ToDense(actor[0], actor[1]), ToDense(actor[2], actor[3]), ToDense(actor[4], actor[5]), -2.0, 1.0};
    int salt = 10;
    for (const char* name : {"q1", "q2", "q1_target", "q2_target"}) {
      std::vector<std::vector<float>> q = {Pattern(10, salt), Pattern(2, salt + 1), Pattern(2, salt + 2),
                                           Pattern(1, salt + 3)};
      agent->SetParameters(name, q);
      critics.push_back({ToDense(q[0], q[1]), ToDense(q[2], q[3])});
      salt += 5;
    }
    batch.size = 3;
    batch.obs = {0.5f, 0.2f, -0.3f, 1.0f, 0.9f, 0.1f, -0.4f, 0.6f, 0.8f};
    batch.next_obs = {0.4f, 0.3f, -0.2f, 0.9f, 0.8f, 0.3f, -0.5f, 0.7f, 0.6f};
    batch.action = {0.1f, -0.2f, -0.7f, 0.4f, 0.9f, 0.0f};
    batch.reward = {0.05f, -1.0f, 0.3f};
    batch.terminated = {0.0f, 1.0f, 0.0f};
    eps_next = {0.3f, -1.1f, 0.0f, 0.5f, -0.4f, 1.2f};
    eps_pi = {-0.6f, 0.2f, 1.4f, -0.3f, 0.1f, 0.7f};
  }

  std::vector<double> Row(const std::vector<float>& v, int r, int cols) const {
    return std::vector<double>(v.begin() + r * cols, v.begin() + (r + 1) * cols);
  }

  std::unique_ptr<SacAgent> agent;
  RefActor ref_actor;
  std::vector<RefCritic> critics;  // q1, q2, q1_target, q2_target
  Batch batch;
  std::vector<float> eps_next, eps_pi;
};

TEST_F(SacLossTest, LossesMatchTheFormulas) {
  const double alpha = 0.5, gamma = 0.9, target_entropy = -2.0;
  double critic = 0, actor = 0, alpha_loss = 0;
  for (int r = 0; r < 3; ++r) {
    auto o = Row(batch.obs, r, 3), o2 = Row(batch.next_obs, r, 3), a = Row(batch.action, r, 2);
    auto [a2, logp2] = ref_actor.Sample(o2, Row(eps_next, r, 2));
    const double q_next = std::min(critics[2](o2, a2), critics[3](o2, a2));
    const double y = batch.reward[r] + gamma * (1.0 - batch.terminated[r]) * (q_next - alpha * logp2);
    critic += std::pow(critics[0](o, a) - y, 2) / 3 + std::pow(critics[1](o, a) - y, 2) / 3;
    auto [api, logp] = ref_actor.Sample(o, Row(eps_pi, r, 2));
    actor += (alpha * logp - std::min(critics[0](o, api), critics[1](o, api))) / 3;
    alpha_loss += -std::log(alpha) * (logp + target_entropy) / 3;
  }
  Losses l = agent->ComputeLosses(batch, eps_next, eps_pi);
  EXPECT_NEAR(l.critic, critic, 1e-5);
  EXPECT_NEAR(l.actor, actor, 1e-5);
  EXPECT_NEAR(l.alpha, alpha_loss, 1e-5);
}

TEST_F(SacLossTest, TerminationStopsBootstrappingButTruncationDoesNot) {
  // With terminated = 0 everywhere (a truncated episode is stored so), the loss changes only through row 1.
  Losses with_term = agent->ComputeLosses(batch, eps_next, eps_pi);
  batch.terminated = {0.0f, 0.0f, 0.0f};
  Losses without = agent->ComputeLosses(batch, eps_next, eps_pi);
  EXPECT_NE(with_term.critic, without.critic);
  EXPECT_DOUBLE_EQ(with_term.actor, without.actor);
}

TEST_F(SacLossTest, UpdateMovesEveryPartAndPolyakAveragesTargets) {
  auto q1_before = agent->Parameters("q1");
  auto target_before = agent->Parameters("q1_target");
  auto actor_before = agent->Parameters("actor");
  const double alpha_before = agent->alpha();
  Rng rng(3);
  UpdateStats st = agent->Update(batch, rng);
  EXPECT_EQ(agent->updates(), 1);
  auto q1_after = agent->Parameters("q1");
  auto target_after = agent->Parameters("q1_target");
  EXPECT_NE(q1_after[0], q1_before[0]);
  EXPECT_NE(agent->Parameters("actor")[0], actor_before[0]);
  // tau = 0.5: target' = 0.5 q1' + 0.5 target.
  for (size_t i = 0; i < target_after[0].size(); ++i) {
    EXPECT_NEAR(target_after[0][i], 0.5 * q1_after[0][i] + 0.5 * target_before[0][i], 1e-6);
  }
  // Adam's first step moves log_alpha by lr against the sign of its gradient, -(logp + target_entropy):
  // alpha falls when the entropy (-logp) exceeds the target.
  EXPECT_NEAR(std::abs(std::log(st.alpha) - std::log(alpha_before)), 3e-4, 1e-6);
  EXPECT_EQ(st.alpha < alpha_before, st.entropy > -2.0);
}

// n random transitions (observations uniform in [0, 1], actions in [-1, 1], rewards in [reward_lo, 1]); every
// terminal_every-th one ends its episode.
void FillRandom(ReplayBuffer& buf, int n, int obs_dim, uint64_t seed, double reward_lo, int terminal_every) {
  Rng data(seed);
  std::vector<float> o(obs_dim), o2(obs_dim);
  for (int k = 0; k < n; ++k) {
    for (auto& x : o) x = static_cast<float>(data.Uniform());
    for (auto& x : o2) x = static_cast<float>(data.Uniform());
    float a[2] = {static_cast<float>(data.Uniform(-1, 1)), static_cast<float>(data.Uniform(-1, 1))};
    buf.Add(o.data(), a, static_cast<float>(data.Uniform(reward_lo, 1)), o2.data(), k % terminal_every == 0);
  }
}

TEST(SacAgent, SameSeedSameUpdatesSameWeightsAndSaveLoadIsExact) {
  SacConfig c;
  c.hidden = 16;
  c.batch_size = 8;
  c.buffer_size = 64;
  for (const char* head : {"mlp", "mlp-torch", "conv"}) {
    c.engine = std::string(head) == "mlp-torch" ? "torch" : "fused";
    c.lidar_head = std::string(head) == "conv" ? "conv" : "mlp";
    c.lidar_near = c.lidar_head == "conv" ? 0.0 : 0.5;
    NetSpec s;
    s.obs_dim = 24;
    s.lidar_offset = 3;
    s.lidar_beams = 16;
    ReplayBuffer buf(64, s.obs_dim, 2);
    FillRandom(buf, 40, s.obs_dim, 5, 0.0, 7);
    SacAgent x(c, s, 11), y(c, s, 11);
    Rng rx(1), ry(1);
    Batch b;
    for (int i = 0; i < 5; ++i) {
      buf.Sample(8, rx, &b);
      x.Update(b, rx);
      buf.Sample(8, ry, &b);
      y.Update(b, ry);
    }
    EXPECT_EQ(x.Parameters("actor"), y.Parameters("actor")) << head;
    // Save x, run x on; load into a fresh agent z, run z on identically: same weights (Adam moments too).
    std::stringstream ss;
    ASSERT_TRUE(x.Save(ss).ok());
    SacAgent z(c, s, 99);
    ASSERT_TRUE(z.Load(ss).ok());
    Rng rz = rx;
    for (int i = 0; i < 3; ++i) {
      buf.Sample(8, rx, &b);
      x.Update(b, rx);
      buf.Sample(8, rz, &b);
      z.Update(b, rz);
    }
    EXPECT_EQ(x.Parameters("actor"), z.Parameters("actor")) << head;
    EXPECT_EQ(x.Parameters("q2_target"), z.Parameters("q2_target")) << head;
    EXPECT_EQ(x.Parameters("log_alpha"), z.Parameters("log_alpha")) << head;
    EXPECT_EQ(z.updates(), 8);

    // TorchScript export runs and agrees with the module's deterministic action.
    const std::string path = ::testing::TempDir() + "/sac_test_policy_" + head + ".pt";
    ASSERT_TRUE(x.ExportTorchScript(path).ok());
    std::vector<float> o(24, 0.3f);
    float na[2];
    x.ActDeterministic(o.data(), 1, na);
    auto env_a = x.ToEnvAction(na);
    auto ts = RunTorchScriptActor(path, o);
    ASSERT_TRUE(ts.ok()) << ts.status().message();
    EXPECT_NEAR((*ts)[0], env_a[0], 1e-5);
    EXPECT_NEAR((*ts)[1], env_a[1], 1e-5);
    std::remove(path.c_str());
  }
}

// Two agents with the same weights, one per engine.
struct EnginePair {
  SacConfig c;
  NetSpec s;
  std::unique_ptr<SacAgent> torch_agent, fused_agent;
  ReplayBuffer buf;
  // critic_state: floats at the end of every row that only the critics read; norm: sac.critic_norm; head:
  // sac.lidar_head ("conv_near": the conv head with near features); history: previous lidar frames;
  // critic_hidden: sac.critic_hidden (the actor is 32 wide).
  explicit EnginePair(int layers, int critic_state = 0, const char* norm = "none", const std::string& head = "mlp",
                      int history = 0, int critic_hidden = 0)
      : buf(256, 24 + 16 * history + critic_state, 2) {
    c.hidden = 32;
    c.critic_hidden = critic_hidden;
    c.hidden_layers = layers;
    c.critic_norm = norm;
    c.lidar_head = head == "mlp" ? "mlp" : "conv";
    if (c.lidar_head == "conv") {
      c.lidar_near = head == "conv_near" ? 0.5 : 0.0;
      c.conv_channels = 4;
      c.conv_features = 8;
    }
    c.batch_size = 16;
    c.buffer_size = 256;
    s.obs_dim = 24 + 16 * history + critic_state;
    s.lidar_history = history;
    s.critic_state = critic_state;
    s.lidar_offset = 3;
    s.lidar_beams = 16;
    s.action_low = {-0.2, -0.5};
    s.action_high = {1.0, 0.5};
    c.engine = "torch";
    torch_agent = std::make_unique<SacAgent>(c, s, 7);
    c.engine = "fused";
    fused_agent = std::make_unique<SacAgent>(c, s, 7);
    FillRandom(buf, 200, s.obs_dim, 9, -1.0, 9);
  }
  // Largest |difference| over every parameter of every network, relative to the parameter's scale.
  double MaxDiff() const {
    double worst = 0;
    for (const char* net : {"actor", "q1", "q2", "q1_target", "q2_target", "log_alpha"}) {
      auto a = torch_agent->Parameters(net), b = fused_agent->Parameters(net);
      for (size_t t = 0; t < a.size(); ++t)
        for (size_t i = 0; i < a[t].size(); ++i)
          worst = std::max(worst, std::abs(static_cast<double>(a[t][i]) - b[t][i]) / (1e-3 + std::abs(a[t][i])));
    }
    return worst;
  }
};

// The fused engine computes the torch engine's update: after 20 updates on the same batches and noise every
// parameter (actor, critics, targets, log_alpha) and every statistic agree to float rounding. A wrong
// gradient term (the entropy term of the actor, min's routing, a bias, the layer norm's backward) or a wrong
// Adam step moves parameters by ~lr = 3e-4 per update, far beyond the tolerance.
TEST(SacAgent, FusedEngineMatchesTorchEngine) {
  struct Case {
    int layers, critic_state;
    const char* norm;
    const char* head;
    int history = 0;
    int critic_hidden = 0;
  };
  for (auto [layers, critic_state, norm, head, history, critic_hidden] :
       {Case{1, 0, "none", "mlp"}, Case{2, 0, "none", "mlp"}, Case{3, 0, "none", "mlp"}, Case{2, 7, "none", "mlp"},
        Case{1, 0, "layer", "mlp"}, Case{2, 0, "layer", "mlp"}, Case{3, 7, "layer", "mlp"},
        Case{2, 0, "none", "mlp", 2},
        Case{1, 0, "none", "conv"}, Case{2, 7, "none", "conv_near"}, Case{2, 0, "layer", "conv_near"},
        Case{2, 7, "none", "conv", 1}, Case{2, 0, "layer", "conv_near", 2}, Case{2, 0, "layer", "mlp", 2, 48},
        Case{3, 7, "none", "conv_near", 1, 20}}) {
    SCOPED_TRACE(std::string(head) + " head, " + norm + " norm, " + std::to_string(layers) + " layers, " +
                 std::to_string(history) + " previous frames, critics " + std::to_string(critic_hidden) + " wide");
    EnginePair p(layers, critic_state, norm, head, history, critic_hidden);
    EXPECT_EQ(p.MaxDiff(), 0.0);
    Rng rt(3), rf(3);
    Batch b;
    for (int i = 0; i < 20; ++i) {
      p.buf.Sample(16, rt, &b);
      UpdateStats st = p.torch_agent->Update(b, rt);
      p.buf.Sample(16, rf, &b);
      UpdateStats sf = p.fused_agent->Update(b, rf);
      EXPECT_NEAR(sf.critic_loss, st.critic_loss, 1e-4 * (1 + std::abs(st.critic_loss))) << i;
      EXPECT_NEAR(sf.actor_loss, st.actor_loss, 1e-4 * (1 + std::abs(st.actor_loss))) << i;
      EXPECT_NEAR(sf.alpha_loss, st.alpha_loss, 1e-5) << i;
      EXPECT_NEAR(sf.alpha, st.alpha, 1e-7) << i;
      EXPECT_NEAR(sf.q_mean, st.q_mean, 1e-5) << i;
      EXPECT_NEAR(sf.entropy, st.entropy, 1e-4) << i;
    }
    EXPECT_LT(p.MaxDiff(), 1e-4) << layers << " layers, critic state " << critic_state;
    float at[2], af[2];
    std::vector<float> o(p.s.obs_dim, 0.2f);
    p.torch_agent->ActDeterministic(o.data(), 1, at);
    p.fused_agent->ActDeterministic(o.data(), 1, af);
    EXPECT_NEAR(at[0], af[0], 1e-5);
    EXPECT_NEAR(at[1], af[1], 1e-5);
  }
}

// An asymmetric actor-critic (sac.critic_pedestrians): the last critic_state floats of every row reach the
// critics and never the actor, in both engines; the exported actor takes the actor's part alone.
TEST(SacAgent, CriticStateReachesTheCriticsOnly) {
  for (const char* engine : {"fused", "torch"}) {
    SacConfig c;
    c.hidden = 16;
    c.batch_size = 8;
    c.buffer_size = 64;
    c.engine = engine;
    NetSpec s;
    s.obs_dim = 31;
    s.critic_state = 7;
    s.lidar_offset = 3;
    s.lidar_beams = 16;
    SacAgent agent(c, s, 4);
    // The actor's first layer reads 24 observation floats and 16 near features; a critic's also the 7 and a.
    EXPECT_EQ(agent.Parameters("actor")[0].size(), 16u * (24 + 16)) << engine;
    EXPECT_EQ(agent.Parameters("q1")[0].size(), 16u * (24 + 16 + 7 + 2)) << engine;

    ReplayBuffer buf(64, s.obs_dim, 2);
    FillRandom(buf, 40, s.obs_dim, 6, -1.0, 5);
    Rng rng(2);
    Batch b;
    for (int i = 0; i < 4; ++i) {
      buf.Sample(8, rng, &b);
      agent.Update(b, rng);
    }
    // Two rows that differ only in the critic state: the same actions.
    std::vector<float> rows(2 * 31, 0.4f);
    for (int k = 24; k < 31; ++k) rows[31 + k] = -3.0f + k;
    float a[4];
    agent.ActDeterministic(rows.data(), 2, a);
    EXPECT_EQ(a[0], a[2]) << engine;
    EXPECT_EQ(a[1], a[3]) << engine;
    // The same batch with another critic state: the critics' loss moves.
    buf.Sample(8, rng, &b);
    std::vector<float> eps(16, 0.3f);
    const Losses before = agent.ComputeLosses(b, eps, eps);
    Batch other = b;
    for (int r = 0; r < 8; ++r)
      for (int k = 24; k < 31; ++k) {
        other.obs[r * 31 + k] += 1.0f;
        other.next_obs[r * 31 + k] -= 1.0f;
      }
    const Losses after = agent.ComputeLosses(other, eps, eps);
    EXPECT_GT(std::abs(after.critic - before.critic), 1e-6) << engine;

    // Exports take 24-float observations and agree with the agent.
    const nlohmann::json doc = agent.ExportPolicyJson({});
    EXPECT_EQ(doc["obs_dim"], 24) << engine;
    const std::string path = ::testing::TempDir() + "/sac_test_critic_state_" + engine + ".pt";
    ASSERT_TRUE(agent.ExportTorchScript(path).ok());
    auto ts = RunTorchScriptActor(path, std::vector<float>(rows.begin(), rows.begin() + 24));
    ASSERT_TRUE(ts.ok()) << ts.status().message();
    const auto env_a = agent.ToEnvAction(a);
    EXPECT_NEAR((*ts)[0], env_a[0], 1e-5) << engine;
    EXPECT_NEAR((*ts)[1], env_a[1], 1e-5) << engine;
    std::remove(path.c_str());
  }
}

// The fused engine's second lane (the two critics side by side) changes the wall-clock, not one bit: two
// agents on the same batches and noise, one switching lanes every few updates, end with the same parameters
// of every network. The networks are wide enough (batch 256, 2 x 256) for the BLAS to take its blocked paths.
// Both lidar heads.
TEST(SacAgent, SecondLaneIsBitIdentical) {
  for (const char* head : {"mlp", "conv"}) {
    SCOPED_TRACE(head);
    SacConfig c;
    c.hidden = 256;
    c.batch_size = 256;
    c.buffer_size = 1024;
    c.engine = "fused";
    c.lidar_head = head;
    c.lidar_near = 0.5;
    NetSpec s;
    s.obs_dim = 143;
    s.lidar_offset = 15;
    s.lidar_beams = 128;
    ReplayBuffer buf(1024, s.obs_dim, 2);
    FillRandom(buf, 600, s.obs_dim, 21, -1.0, 11);
    SacAgent one(c, s, 4), two(c, s, 4);
    EXPECT_EQ(one.SetLanes(1), 1);
    EXPECT_EQ(two.SetLanes(2), 2);
    Rng r1(8), r2(8);
    Batch b;
    for (int i = 0; i < 12; ++i) {
      if (i == 8) two.SetLanes(1);   // lanes may change between updates
      if (i == 10) two.SetLanes(2);
      buf.Sample(256, r1, &b);
      const UpdateStats s1 = one.Update(b, r1);
      buf.Sample(256, r2, &b);
      const UpdateStats s2 = two.Update(b, r2);
      EXPECT_EQ(s1.critic_loss, s2.critic_loss) << i;
      EXPECT_EQ(s1.actor_loss, s2.actor_loss) << i;
    }
    for (const char* net : {"actor", "q1", "q2", "q1_target", "q2_target", "log_alpha"}) {
      EXPECT_EQ(one.Parameters(net), two.Parameters(net)) << net;
    }
    // The torch engine has no second lane.
    c.engine = "torch";
    SacAgent t(c, s, 4);
    EXPECT_EQ(t.SetLanes(2), 1);
  }
}

// A task that throws on either side of a lane reaches the caller as the exception, and the lane runs on.
TEST(Lane, RethrowsWhatEitherSideThrowsAndKeepsRunning) {
  fused::Lane lane;
  int ran = 0;
  EXPECT_THROW(lane.Both([&] { ++ran; }, [] { throw std::runtime_error("lane"); }), std::runtime_error);
  EXPECT_THROW(lane.Both([] { throw std::logic_error("caller"); }, [&] { ++ran; }), std::logic_error);
  lane.Both([&] { ++ran; }, [&] { ++ran; });
  EXPECT_EQ(ran, 4);
}

// A checkpoint written by either engine resumes on the other with Adam's moments and step count: the next
// updates agree as above (a lost moment would make the resumed step a fresh Adam step of size lr).
TEST(SacAgent, CheckpointsCrossEngines) {
  for (bool torch_first : {true, false}) {
    EnginePair p(2);
    SacAgent& writer = torch_first ? *p.torch_agent : *p.fused_agent;
    Rng r(5);
    Batch b;
    for (int i = 0; i < 10; ++i) {
      p.buf.Sample(16, r, &b);
      writer.Update(b, r);
    }
    std::stringstream s1, s2;
    ASSERT_TRUE(writer.Save(s1).ok());
    s2.str(s1.str());
    SacConfig c = p.c;
    c.engine = "torch";
    SacAgent t(c, p.s, 99);
    c.engine = "fused";
    SacAgent f(c, p.s, 98);
    ASSERT_TRUE(t.Load(s1).ok());
    ASSERT_TRUE(f.Load(s2).ok());
    EXPECT_EQ(t.Parameters("q2_target"), f.Parameters("q2_target"));
    EXPECT_EQ(f.updates(), 10);
    Rng rt = r, rf = r;
    for (int i = 0; i < 5; ++i) {
      p.buf.Sample(16, rt, &b);
      t.Update(b, rt);
      p.buf.Sample(16, rf, &b);
      f.Update(b, rf);
    }
    double worst = 0;
    for (const char* net : {"actor", "q1", "q2_target"}) {
      auto x = t.Parameters(net), y = f.Parameters(net);
      for (size_t k = 0; k < x.size(); ++k)
        for (size_t i = 0; i < x[k].size(); ++i)
          worst = std::max(worst, std::abs(static_cast<double>(x[k][i]) - y[k][i]) / (1e-3 + std::abs(x[k][i])));
    }
    EXPECT_LT(worst, 1e-4) << (torch_first ? "torch -> fused" : "fused -> torch");
  }
}

}  // namespace
}  // namespace socnav::rl
