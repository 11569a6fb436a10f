// The three deployment paths of a SAC actor agree: the torch module, the TorchScript export (policy.pt) and
// the Eigen actor of policy.json that evaluation runs.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "core/base/rng.h"
#include "core/env/env.h"
#include "core/eval/mlp_actor.h"
#include "core/rl/sac.h"

namespace socnav {
namespace {

TEST(PolicyExport, TorchTorchScriptAndEigenActorsAgree) {
  struct Case {
    const char* head;
    double near;
    int history;
  };
  for (auto [head, near, history] : {Case{"mlp", 0.0, 0}, Case{"mlp", 0.25, 0}, Case{"mlp", 0.25, 2},
                                     Case{"conv", 0.0, 0}, Case{"conv", 0.25, 0}, Case{"conv", 0.25, 2}}) {
    SCOPED_TRACE(std::string(head) + " near " + std::to_string(near) + ", " + std::to_string(history) + " frames");
    rl::SacConfig c;
    c.lidar_head = head;
    c.lidar_near = near;
    c.hidden = 64;
    rl::NetSpec s;
    s.obs_dim = env::kObsDim + history * env::kLidarBeams;
    s.lidar_history = history;
    s.lidar_offset = env::kLidarOffset;
    s.lidar_beams = env::kLidarBeams;
    s.action_low = {-0.2, -0.5};
    s.action_high = {1.0, 0.5};
    rl::SacAgent agent(c, s, 7);
    auto actor = eval::MlpActor::FromJson(agent.ExportPolicyJson({{"name", "test"}}));
    ASSERT_TRUE(actor.ok()) << actor.status().message();
    EXPECT_EQ(actor->info()["name"], "test");
    const std::string pt = ::testing::TempDir() + "/policy_export_test.pt";
    ASSERT_TRUE(agent.ExportTorchScript(pt).ok());
    Rng rng(3);
    for (int trial = 0; trial < 20; ++trial) {
      std::vector<float> obs(s.obs_dim);
      for (auto& x : obs) x = static_cast<float>(rng.Uniform(-1.0, 1.0));
      for (int i = 0; i < env::kLidarBeams; ++i) obs[env::kLidarOffset + i] = static_cast<float>(rng.Uniform(0.0, 1.0));
      for (int i = env::kObsDim; i < s.obs_dim; ++i) obs[i] = static_cast<float>(rng.Uniform(0.0, 1.0));  // ranges
      float na[2];
      agent.ActDeterministic(obs.data(), 1, na);
      auto torch_a = agent.ToEnvAction(na);
      auto eigen_a = actor->Act(obs.data());
      auto ts_a = rl::RunTorchScriptActor(pt, obs);
      ASSERT_TRUE(ts_a.ok()) << ts_a.status().message();
      for (int i = 0; i < 2; ++i) {
        EXPECT_NEAR(eigen_a[i], torch_a[i], 1e-5) << head;
        EXPECT_NEAR((*ts_a)[i], torch_a[i], 1e-5) << head;
        EXPECT_GE(eigen_a[i], s.action_low[i]);
        EXPECT_LE(eigen_a[i], s.action_high[i]);
      }
    }
    std::remove(pt.c_str());
  }
}

}  // namespace
}  // namespace socnav
