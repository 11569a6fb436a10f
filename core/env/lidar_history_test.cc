#include "core/env/lidar_history.h"

#include <gtest/gtest.h>

#include <vector>

#include "core/env/env.h"

namespace socnav::env {
namespace {

// An observation whose lidar ranges all read `range` and whose other entries read `other`.
std::vector<float> Obs(float range, float other) {
  std::vector<float> o(kObsDim, other);
  for (int i = 0; i < kLidarBeams; ++i) o[kLidarOffset + i] = range;
  return o;
}

TEST(LidarHistory, PreviousFramesFollowTheObservationMostRecentFirst) {
  LidarHistory h(2);
  EXPECT_EQ(h.dim(), kObsDim + 2 * kLidarBeams);
  std::vector<float> out(h.dim());
  const auto o0 = Obs(0.5f, 0.1f), o1 = Obs(0.4f, 0.2f), o2 = Obs(0.3f, 0.3f);
  // First step: nothing has moved, both previous frames are the first frame.
  h.Start(o0.data());
  h.Compose(o0.data(), out.data());
  EXPECT_EQ(std::vector<float>(out.begin(), out.begin() + kObsDim), o0);
  EXPECT_EQ(out[kObsDim], 0.5f);
  EXPECT_EQ(out[kObsDim + kLidarBeams], 0.5f);
  // After two steps: [o2, lidar of o1, lidar of o0].
  h.Advance(o0.data());
  h.Advance(o1.data());
  h.Compose(o2.data(), out.data());
  EXPECT_EQ(std::vector<float>(out.begin(), out.begin() + kObsDim), o2);
  for (int i = 0; i < kLidarBeams; ++i) {
    EXPECT_EQ(out[kObsDim + i], 0.4f);
    EXPECT_EQ(out[kObsDim + kLidarBeams + i], 0.5f);
  }
  // The other entries of a past observation are not part of the history.
  EXPECT_EQ(out[out.size() - 1], 0.5f);
  // A new episode forgets the old one.
  h.Start(o2.data());
  h.Compose(o2.data(), out.data());
  EXPECT_EQ(out[kObsDim], 0.3f);
  EXPECT_EQ(out[kObsDim + kLidarBeams], 0.3f);
}

TEST(LidarHistory, NoFramesIsTheEnvironmentsObservation) {
  LidarHistory h(0);
  EXPECT_EQ(h.dim(), kObsDim);
  const auto o = Obs(0.7f, 0.2f);
  std::vector<float> out(h.dim());
  h.Start(o.data());
  h.Advance(o.data());
  h.Compose(o.data(), out.data());
  EXPECT_EQ(out, o);
}

TEST(LidarHistory, StateRoundTripsExactlyAndBadStateIsRefused) {
  LidarHistory a(1), b(1);
  auto o = Obs(0.0f, 0.0f);
  for (int i = 0; i < kLidarBeams; ++i) o[kLidarOffset + i] = 1.0f / (3.0f + static_cast<float>(i));
  a.Start(o.data());
  ASSERT_TRUE(b.LoadState(nlohmann::json::parse(a.SaveState().dump())).ok());
  std::vector<float> oa(a.dim()), ob(b.dim());
  a.Compose(o.data(), oa.data());
  b.Compose(o.data(), ob.data());
  EXPECT_EQ(oa, ob);
  EXPECT_FALSE(b.LoadState(nlohmann::json::array({1.0, 2.0})).ok());
  EXPECT_FALSE(b.LoadState("x").ok());
}

}  // namespace
}  // namespace socnav::env
