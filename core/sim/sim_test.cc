#include "core/sim/sim.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "core/base/rng.h"
#include "core/geom/geom.h"

namespace socnav::sim {
namespace {

std::shared_ptr<const layout::Layout> Room() {
  // An empty 10 x 10 m world: its border is the only wall.
  auto doc = nlohmann::json::parse(R"({
    "name": "room", "world": [10, 10],
    "walls": [{"box": [6, 4, 7, 6]}],
    "robot": {"routes": [{"start": {"centre": [2, 2], "radius": 0.2}, "goal": {"centre": [8, 8], "radius": 0.2}}]}
  })");
  auto l = layout::ParseLayout(doc, "room.json");
  EXPECT_TRUE(l.ok()) << l.status().message();
  return *l;
}

TEST(DiffDrive, FollowsTheClosedFormArc) {
  DiffDriveLimits lim;
  lim.accel_v = lim.accel_w = 1e9;  // no controller lag: the pure unicycle
  DiffDriveState s;
  s.position = Vec2(1, 2);
  s.heading = 0.3;
  const double v = 0.8, w = 0.4, t = 2.5;
  StepDiffDrive(&s, v, w, lim, t, 10);
  const double r = v / w;
  const Vec2 centre = Vec2(1, 2) + r * Vec2(-std::sin(0.3), std::cos(0.3));
  const Vec2 expected = centre + r * Vec2(std::sin(0.3 + w * t), -std::cos(0.3 + w * t));
  EXPECT_NEAR((s.position - expected).norm(), 0.0, 1e-9);
  EXPECT_NEAR(s.heading, 0.3 + w * t, 1e-9);
}

TEST(DiffDrive, ClipsCommandsAndLimitsAcceleration) {
  DiffDriveLimits lim;
  DiffDriveState s;
  StepDiffDrive(&s, 5.0, -3.0, lim, 0.25, 10);
  EXPECT_NEAR(s.v, 0.625, 1e-9);        // 2.5 m/s^2 for 0.25 s
  EXPECT_NEAR(s.w, -0.5, 1e-9);         // clipped to w_max, reached within 0.125 s at 4 rad/s^2
  StepDiffDrive(&s, 5.0, 0.0, lim, 1.0, 10);
  EXPECT_NEAR(s.v, 1.0, 1e-9);          // clipped to v_max
  StepDiffDrive(&s, -1.0, 0.0, lim, 2.0, 10);
  EXPECT_NEAR(s.v, -0.2, 1e-9);         // clipped to v_min
}

TEST(Lidar, RangesMatchAnalyticDistances) {
  auto room = Room();
  Lidar lidar(*room, 128, 1.5 * M_PI, 10.0);
  std::vector<float> r(128);
  // At (3, 5) facing +x: the box's face x = 6 is 3 m ahead; the beam at angle a hits it at 3 / cos(a) while
  // |3 tan a| < 1; the room's border at y = 10 is straight up (5 m) and x = 0 straight behind.
  lidar.Scan({3, 5}, 0.0, nullptr, 0, 0.3, r.data());
  for (int i = 0; i < 128; ++i) {
    const double a = -0.75 * M_PI + i * 1.5 * M_PI / 127;
    if (std::abs(3 * std::tan(a)) < 0.95 && std::abs(a) < M_PI / 2) {
      EXPECT_NEAR(r[i], 3.0 / std::cos(a), 1e-5) << i;
    }
    if (std::abs(a - M_PI / 2) < 1e-9) {
      EXPECT_NEAR(r[i], 5.0, 1e-5);
    }
  }
  // A pedestrian disc 2 m ahead on the middle beam when facing +y from (3, 5): 2 - 0.3.
  Vec2 ped(3, 7.3);
  lidar.Scan({3, 5}, M_PI / 2, &ped, 1, 0.3, r.data());
  // Beams 63 and 64 straddle the heading at +-0.0186 rad: range = the circle intersection.
  const double a = 0.75 * M_PI / 127;
  const double b = 2.3 * std::cos(a), disc = b * b - (2.3 * 2.3 - 0.09);
  EXPECT_NEAR(r[63], b - std::sqrt(disc), 1e-5);
  EXPECT_NEAR(r[64], b - std::sqrt(disc), 1e-5);
  // Out-of-range beams report the max range: facing the open room from its middle, far walls beyond 10 m? none
  // here, so check max range on a tiny range sensor instead.
  Lidar short_lidar(*room, 16, 1.5 * M_PI, 1.0);
  std::vector<float> s(16);
  short_lidar.Scan({3, 5}, 0.0, nullptr, 0, 0.3, s.data());
  for (float v : s) EXPECT_FLOAT_EQ(v, 1.0f);
}

TEST(Lidar, ApproximateAtan2IsWithin2e5RadEverywhere) {
  Rng rng(5);
  double worst = 0.0;
  auto check = [&](double y, double x) {
    const double d = std::abs(geom::WrapAngle(detail::ApproxAtan2(y, x) - std::atan2(y, x)));
    worst = std::max(worst, d);
  };
  for (int i = 0; i < 200000; ++i) check(rng.Uniform(-20, 20), rng.Uniform(-20, 20));
  for (int i = 0; i < 20000; ++i) {
    const double a = rng.Uniform(-M_PI, M_PI), r = std::exp(rng.Uniform(-20, 5));
    check(r * std::sin(a), r * std::cos(a));
  }
  for (double v : {1.0, -1.0, 1e-300, 3.5}) {  // the axes and the diagonals
    check(0.0, v), check(v, 0.0), check(v, v), check(v, -v), check(-0.0, v);
  }
  EXPECT_LT(worst, 2e-5);
}

// Scan (approximate beam intervals) writes exactly ScanReference's ranges (std::atan2), on every shipped
// layout, from random free poses (some a robot radius from a wall), with pedestrian discs about.
TEST(Lidar, ScanIsBitwiseTheReferenceScanOnEveryLayout) {
  Rng rng(11);
  int layouts = 0;
  for (const std::string& name : layout::LayoutNames()) {
    auto l = layout::LoadNamed(name);
    ASSERT_TRUE(l.ok()) << name << ": " << l.status().message();
    const layout::Layout& L = **l;
    Lidar lidar(L, 128, 270.0 * M_PI / 180.0, 10.0);
    std::vector<float> fast(128), ref(128);
    int poses = 0;
    for (int k = 0; k < 20000 && poses < 300; ++k) {
      const Vec2 p(rng.Uniform(L.world_min.x(), L.world_max.x()), rng.Uniform(L.world_min.y(), L.world_max.y()));
      if (L.grid.ClearanceAt(p) < 0.2) continue;
      ++poses;
      Vec2 discs[6];
      for (Vec2& d : discs) d = p + Vec2(rng.Uniform(-4, 4), rng.Uniform(-4, 4));
      const double heading = rng.Uniform(-M_PI, M_PI);
      const int n = poses % 7;
      lidar.Scan(p, heading, discs, n, 0.24, fast.data());
      lidar.ScanReference(p, heading, discs, n, 0.24, ref.data());
      for (int i = 0; i < 128; ++i) {
        ASSERT_EQ(fast[i], ref[i]) << name << " beam " << i << " at (" << p.transpose() << ") heading " << heading;
      }
    }
    EXPECT_GT(poses, 100) << name;
    ++layouts;
  }
  EXPECT_GE(layouts, 10);
}

TEST(ContactWorld, ClassifiesPedestrianAndObstacleContacts) {
  auto room = Room();
  ContactWorld world(*room, 0.18, 0.3, 4);
  Vec2 peds[2] = {{2, 2}, {8, 8}};
  world.SetPoses({4, 5}, 0.0, peds, 2);
  EXPECT_EQ(world.Update(), Contact::kNone);
  world.SetPoses({2.45, 2}, 0.0, peds, 2);   // 0.45 < 0.18 + 0.3
  EXPECT_EQ(world.Update(), Contact::kPedestrian);
  world.SetPoses({2.55, 2}, 0.0, peds, 2);   // apart again
  EXPECT_EQ(world.Update(), Contact::kNone);
  world.SetPoses({5.85, 5}, 0.0, peds, 2);   // 0.15 from the box face x = 6
  EXPECT_EQ(world.Update(), Contact::kObstacle);
  world.SetPoses({0.1, 5}, 0.0, peds, 2);    // into the world's border
  EXPECT_EQ(world.Update(), Contact::kObstacle);
  world.SetPoses({2.45, 2}, 0.0, peds, 0);   // pedestrians parked: no contact
  EXPECT_EQ(world.Update(), Contact::kNone);
}

}  // namespace
}  // namespace socnav::sim
