#include "core/eval/mlp_actor.h"

#include <gtest/gtest.h>

#include <cmath>

namespace socnav::eval {
namespace {

nlohmann::json Dense(int in, int out, std::vector<float> w, std::vector<float> b) {
  return {{"in", in}, {"out", out}, {"weight", w}, {"bias", b}};
}

// Values worked out by hand in the comments.
TEST(MlpActor, MlpHeadMatchesHandComputedForward) {
  nlohmann::json doc = {{"format", "socnav-policy/1"}, {"obs_dim", 4}, {"lidar_offset", 1}, {"lidar_beams", 2},
                        {"action_low", {-0.2, -0.5}}, {"action_high", {1.0, 0.5}},
                        {"lidar_head", {{"type", "mlp"}}},
                        // h = relu([x0, x1 + x2 + 2 x3 - 0.5, -x0]) = [1, 1.5, 0] for x = [1, 2, -1, 0.5]
                        {"trunk", {Dense(4, 3, {1, 0, 0, 0, 0, 1, 1, 2, -1, 0, 0, 0}, {0, -0.5, 0})}},
                        // m = [h0 + h1 + 5 h2, -h1 + 5 h2 + 0.5] = [2.5, -1]
                        {"mean", Dense(3, 2, {1, 1, 5, 0, -1, 5}, {0, 0.5})}};
  auto actor = MlpActor::FromJson(doc);
  ASSERT_TRUE(actor.ok()) << actor.status().message();
  const float obs[4] = {1, 2, -1, 0.5};
  auto m = actor->Mean(obs);
  EXPECT_FLOAT_EQ(m[0], 2.5f);
  EXPECT_FLOAT_EQ(m[1], -1.0f);
  auto a = actor->Act(obs);
  EXPECT_NEAR(a[0], -0.2 + 0.5 * (std::tanh(2.5) + 1.0) * 1.2, 1e-6);
  EXPECT_NEAR(a[1], -0.5 + 0.5 * (std::tanh(-1.0) + 1.0) * 1.0, 1e-6);
}

TEST(MlpActor, ConvHeadMatchesHandComputedForward) {
  nlohmann::json conv = {{"in", 1}, {"out", 1}, {"kernel", 2}, {"stride", 1}, {"weight", {-1, 1}}, {"bias", {0.5}}};
  nlohmann::json doc = {{"format", "socnav-policy/1"}, {"obs_dim", 5}, {"lidar_offset", 1}, {"lidar_beams", 3},
                        {"action_low", {-1, -1}}, {"action_high", {1, 1}},
                        // lidar [1, 2, 4] -> conv [-1 + 2 + .5, -2 + 4 + .5] = [1.5, 2.5] -> linear 1.5 - 5 + 4 = .5
                        {"lidar_head", {{"type", "conv"}, {"convs", {conv}}, {"linear", Dense(2, 1, {1, -2}, {4})}}},
                        // trunk reads [x0, x4, lidar feature] = [0.3, 0.7, 0.5] -> [1.5, 1.0]
                        {"trunk", {Dense(3, 2, {1, 1, 1, 0, 0, 2}, {0, 0})}},
                        {"mean", Dense(2, 2, {1, 0, 0, 1}, {0, 0})}};
  auto actor = MlpActor::FromJson(doc);
  ASSERT_TRUE(actor.ok()) << actor.status().message();
  const float obs[5] = {0.3f, 1, 2, 4, 0.7f};
  auto m = actor->Mean(obs);
  EXPECT_FLOAT_EQ(m[0], 1.5f);
  EXPECT_FLOAT_EQ(m[1], 1.0f);
  auto a = actor->Act(obs);
  EXPECT_NEAR(a[0], std::tanh(1.5), 1e-6);
}

TEST(MlpActor, BadFilesGetMessagesNamingTheField) {
  nlohmann::json doc = {{"format", "socnav-policy/1"}, {"obs_dim", 4}, {"lidar_offset", 1}, {"lidar_beams", 2},
                        {"action_low", {-0.2, -0.5}}, {"action_high", {1.0, 0.5}},
                        {"lidar_head", {{"type", "mlp"}}},
                        {"trunk", {Dense(4, 3, {1, 0, 0}, {0, -0.5, 0})}},
                        {"mean", Dense(3, 2, {1, 1, 5, 0, -1, 5}, {0, 0.5})}};
  auto actor = MlpActor::FromJson(doc, "p.json");
  ASSERT_FALSE(actor.ok());
  EXPECT_NE(actor.status().message().find("trunk[0].weight"), std::string::npos) << actor.status().message();
  doc["trunk"][0] = Dense(5, 3, std::vector<float>(15, 0.f), {0, 0, 0});
  actor = MlpActor::FromJson(doc, "p.json");
  ASSERT_FALSE(actor.ok());
  EXPECT_NE(actor.status().message().find("trunk[0].in"), std::string::npos) << actor.status().message();
  EXPECT_FALSE(MlpActor::Load("/nonexistent/policy.json").ok());
}

}  // namespace
}  // namespace socnav::eval
