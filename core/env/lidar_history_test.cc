#include "core/env/lidar_history.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <vector>

#include "core/env/env.h"
#include "core/layout/layout.h"
#include "core/sim/sim.h"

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

// Started mid-episode from the observations before (a failure restart), the history is the one the episode had
// there: with as many as the frames, with fewer (near the episode's start), and with none.
TEST(LidarHistory, StartedMidEpisodeIsTheHistoryTheEpisodeHad) {
  std::vector<std::vector<float>> o;
  for (int t = 0; t < 5; ++t) o.push_back(Obs(0.9f - 0.1f * static_cast<float>(t), 0.1f * static_cast<float>(t)));
  for (int now = 0; now < 5; ++now) {
    LidarHistory stepped(2), started(2);
    stepped.Start(o[0].data());
    for (int t = 0; t < now; ++t) stepped.Advance(o[t].data());
    const std::vector<std::vector<float>> before(o.begin() + std::max(0, now - 2), o.begin() + now);
    started.StartMidEpisode(before, o[now].data());
    std::vector<float> a(stepped.dim()), b(started.dim());
    stepped.Compose(o[now].data(), a.data());
    started.Compose(o[now].data(), b.data());
    EXPECT_EQ(a, b) << "at step " << now;
  }
  // At step 3: lidar of o2, then of o1.
  LidarHistory h(2);
  h.StartMidEpisode({o[1], o[2]}, o[3].data());
  std::vector<float> out(h.dim());
  h.Compose(o[3].data(), out.data());
  EXPECT_FLOAT_EQ(out[kObsDim], 0.7f);
  EXPECT_FLOAT_EQ(out[kObsDim + kLidarBeams], 0.8f);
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

// The reflection reads every lidar frame backwards and negates the goal bearing's sine and the waypoints' y;
// nothing else moves, and twice is the identity.
TEST(MirrorAgentObservation, ReflectsEveryFrameAndTheRobotFrameY) {
  const int frames = 2;
  std::vector<float> o(LidarHistory::Dim(frames));
  for (size_t i = 0; i < o.size(); ++i) o[i] = 0.001f * static_cast<float>(i) - 0.2f;
  std::vector<float> m = o;
  MirrorAgentObservation(m.data(), frames);
  EXPECT_EQ(m[kGoalOffset], o[kGoalOffset]);          // goal distance
  EXPECT_EQ(m[kGoalOffset + 1], o[kGoalOffset + 1]);  // cos of the bearing
  EXPECT_EQ(m[kGoalOffset + 2], -o[kGoalOffset + 2]);  // sin of the bearing
  for (int f = 0; f <= frames; ++f) {
    const int base = f == 0 ? kLidarOffset : kObsDim + (f - 1) * kLidarBeams;
    for (int i = 0; i < kLidarBeams; ++i) EXPECT_EQ(m[base + i], o[base + kLidarBeams - 1 - i]) << f << " " << i;
  }
  for (int k = 0; k < kNumWaypoints; ++k) {
    EXPECT_EQ(m[kWaypointOffset + 2 * k], o[kWaypointOffset + 2 * k]);
    EXPECT_EQ(m[kWaypointOffset + 2 * k + 1], -o[kWaypointOffset + 2 * k + 1]);
  }
  MirrorAgentObservation(m.data(), frames);
  EXPECT_EQ(m, o);
}

// What the reflection stands for, checked against the lidar itself: in the mirror image of a shipped layout
// (y -> y_min + y_max - y), at the mirror pose and among the mirrored pedestrians, the scan is the original
// one read backwards.
TEST(MirrorAgentObservation, IsTheScanAtTheMirrorPoseInTheMirroredLayout) {
  auto lay = layout::LoadNamed("WALLS-H");
  ASSERT_TRUE(lay.ok()) << lay.status().message();
  const layout::Layout& l = **lay;
  const double axis = l.world_min.y() + l.world_max.y();
  auto flip = [&](const geom::Vec2& p) { return geom::Vec2(p.x(), axis - p.y()); };
  layout::Layout mirrored = l;
  // The free side stays on each segment's right: a reflected segment runs the other way.
  for (geom::Segment& s : mirrored.segments) s = {flip(s.b), flip(s.a)};
  const LidarConfig c;
  sim::Lidar lidar(l, kLidarBeams, c.fov, c.range_max), mirror_lidar(mirrored, kLidarBeams, c.fov, c.range_max);
  const std::vector<geom::Vec2> peds = {{5.2, 5.1}, {6.0, 3.9}, {9.5, 10.4}};
  std::vector<geom::Vec2> mirror_peds;
  for (const auto& p : peds) mirror_peds.push_back(flip(p));
  int hits = 0;
  for (const auto& [pos, heading] : std::vector<std::pair<geom::Vec2, double>>{
           {{4.5, 4.5}, 0.3}, {{10.0, 10.0}, -2.0}, {{4.0, 15.0}, 2.7}}) {
    std::vector<float> obs(kObsDim, 0.0f), scan(kLidarBeams), mirror_scan(kLidarBeams);
    lidar.Scan(pos, heading, peds.data(), static_cast<int>(peds.size()), 0.3, scan.data());
    mirror_lidar.Scan(flip(pos), -heading, mirror_peds.data(), static_cast<int>(mirror_peds.size()), 0.3,
                      mirror_scan.data());
    std::copy(scan.begin(), scan.end(), obs.begin() + kLidarOffset);
    MirrorAgentObservation(obs.data(), 0);
    for (int i = 0; i < kLidarBeams; ++i) {
      EXPECT_NEAR(obs[kLidarOffset + i], mirror_scan[i], 1e-4) << "beam " << i << " at (" << pos.x() << ", " << pos.y() << ")";
      hits += scan[i] < c.range_max - 1e-3;
    }
  }
  EXPECT_GT(hits, 200);  // the scans see walls and pedestrians, not open space
}

}  // namespace
}  // namespace socnav::env
