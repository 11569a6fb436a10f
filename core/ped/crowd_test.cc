#include "core/ped/crowd.h"

#include <fstream>
#include <set>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/layout/layout.h"

namespace socnav::ped {
namespace {

using geom::Vec2;

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// CIRCLE's geometry with "paired": true instead of CrowdNav's circle crossing.
Result<std::shared_ptr<const layout::Layout>> PairedCircle() {
  nlohmann::json doc = nlohmann::json::parse(ReadText(layout::LayoutDir() + "/CIRCLE.json"));
  doc["pedestrians"].erase("circle");
  doc["pedestrians"]["paired"] = true;
  return layout::ParseLayout(doc, "paired-circle", layout::LayoutDir());
}

// A paired layout: each pedestrian crosses to the end area paired with its start (here its antipode), then
// walks back to where it started, and so on.
TEST(Crowd, PairedPedestriansWalkToTheirAntipodeAndBack) {
  auto layout = PairedCircle();
  ASSERT_TRUE(layout.ok()) << layout.status().message();
  ASSERT_TRUE((*layout)->pedestrians_paired);
  PedestrianRouter router(*layout, 0.35);
  OrcaObstacles obstacles((*layout)->outlines, /*as_given=*/true);
  CrowdParams params;
  params.pref_speed = params.max_speed = 1.0;
  Crowd crowd(**layout, router, obstacles, params);
  Rng rng(7);
  ASSERT_TRUE(crowd.Spawn(5, Vec2(10, 6), 1.0, rng).ok());
  const Vec2 centre(10, 10);
  std::vector<Vec2> start = crowd.positions();
  for (int i = 0; i < crowd.size(); ++i) {
    // The first goal is the antipode of the start (both areas have radius 0.3).
    EXPECT_LT((crowd.goals()[i] - (2 * centre - start[i])).norm(), 0.7) << i;
  }
  std::vector<int> legs(crowd.size(), 0);
  for (int step = 0; step < 400; ++step) {
    crowd.ComputeVelocities(nullptr, 0.25, rng);
    crowd.Advance(0.25);
    for (int i = 0; i < crowd.size(); ++i) {
      if (crowd.arrivals()[i] > legs[i]) {
        legs[i] = crowd.arrivals()[i];
        // After an odd number of arrivals the pedestrian heads home, after an even number to the antipode.
        const Vec2 expect = legs[i] % 2 == 1 ? start[i] : Vec2(2 * centre - start[i]);
        EXPECT_LT((crowd.goals()[i] - expect).norm(), 0.7) << "pedestrian " << i << " leg " << legs[i];
      }
    }
  }
  for (int i = 0; i < crowd.size(); ++i) EXPECT_GE(legs[i], 2) << "pedestrian " << i << " did not go back and forth";
}

// CIRCLE is CrowdNav's circle crossing: random starts within the noise of the 4 m circle, spaced 0.2 m beyond
// touching from every agent and goal, goals reflected through the centre; pedestrians reach them and stay.
TEST(Crowd, CircleCrossingIsCrowdNavs) {
  auto layout = layout::LoadNamed("CIRCLE");
  ASSERT_TRUE(layout.ok()) << layout.status().message();
  const layout::CircleCrossing& c = (*layout)->pedestrian_circle;
  ASSERT_TRUE(c.enabled);
  PedestrianRouter router(*layout, 0.35);
  OrcaObstacles obstacles((*layout)->outlines, /*as_given=*/true);
  CrowdParams params;
  params.pref_speed = params.max_speed = 1.0;
  params.goal_tolerance = 0.3;
  const Vec2 robot_start(10, 6), robot_goal(10, 14);
  std::set<long> angles;  // in 10-degree bins, over many episodes
  for (uint64_t seed = 1; seed <= 40; ++seed) {
    Crowd crowd(**layout, router, obstacles, params);
    Rng rng(seed);
    ASSERT_TRUE(crowd.Spawn(5, robot_start, 0.68, rng, &robot_goal).ok());
    const auto& p = crowd.positions();
    const auto& g = crowd.goals();
    for (int i = 0; i < crowd.size(); ++i) {
      const Vec2 off = p[i] - c.centre;
      EXPECT_LE(std::abs(off.norm() - c.radius), c.noise * std::sqrt(2.0) + 1e-9);
      EXPECT_LT((g[i] - (2 * c.centre - p[i])).norm(), 1e-9) << "the goal is the start reflected through the centre";
      EXPECT_GE((p[i] - robot_start).norm(), 0.68);
      EXPECT_GE((p[i] - robot_goal).norm(), 0.68);
      EXPECT_GE((g[i] - robot_start).norm(), 0.68);
      for (int j = 0; j < i; ++j) {
        EXPECT_GE((p[i] - p[j]).norm(), 0.8 - 1e-9);
        EXPECT_GE((p[i] - g[j]).norm(), 0.8 - 1e-9);
      }
      angles.insert(std::lround(std::atan2(off.y(), off.x()) * 18 / M_PI));
    }
    if (seed > 3) continue;
    // Walked for 40 s, every pedestrian reaches its goal once and is still near it at the end.
    for (int step = 0; step < 160; ++step) {
      crowd.ComputeVelocities(nullptr, 0.25, rng);
      crowd.Advance(0.25);
    }
    for (int i = 0; i < crowd.size(); ++i) {
      EXPECT_EQ(crowd.arrivals()[i], 1) << "seed " << seed << " pedestrian " << i;
      EXPECT_LT((crowd.positions()[i] - g[i]).norm(), 0.6) << "seed " << seed << " pedestrian " << i;
    }
    EXPECT_EQ(crowd.goals(), g) << "a pedestrian took a new goal";
  }
  EXPECT_GE(angles.size(), 30u) << "starts are not spread round the circle";
}

// No backing off: a pedestrian that ORCA turns away from where it wants to go (here, with a small
// backoff_angle, any real deviation) stays put, holds the pedestrians within stop_radius, and takes a new
// goal after stop_patience held steps; with backoff_angle = pi nobody is held.
TEST(Crowd, PedestrianSentAwayFromItsWayIsHeldWithItsNeighbours) {
  auto layout = PairedCircle();
  ASSERT_TRUE(layout.ok()) << layout.status().message();
  PedestrianRouter router(*layout, 0.35);
  OrcaObstacles obstacles((*layout)->outlines, /*as_given=*/true);
  for (double backoff : {0.2, M_PI}) {
    CrowdParams params;
    params.backoff_angle = backoff;
    params.stop_radius = 1.0;
    params.stop_patience = 5;
    Crowd crowd(**layout, router, obstacles, params);
    Rng rng(3);
    // p0 walks towards +x (its antipode), p1 is 0.8 m beside it, p2 far from both.
    crowd.Place({Vec2(8.0, 10.0), Vec2(8.0, 10.8), Vec2(12.0, 6.0)}, rng);
    ASSERT_GT(crowd.goals()[0].x(), 11.0);
    // An agent the crowd does not steer, standing right in p0's way and seen rushing at it.
    OrcaAgent blocker;
    blocker.position = Vec2(8.75, 10.0);
    blocker.velocity = Vec2(-2.0, 0.0);
    blocker.radius = 0.3;
    blocker.steered = false;
    const std::vector<Vec2> before = crowd.positions();
    crowd.ComputeVelocities(&blocker, 0.25, rng);
    crowd.Advance(0.25);
    if (backoff < M_PI) {
      EXPECT_TRUE(crowd.held(0));
      EXPECT_TRUE(crowd.held(1)) << "a neighbour within stop_radius is held too";
      EXPECT_FALSE(crowd.held(2));
      EXPECT_EQ(crowd.positions()[0], before[0]);
      EXPECT_EQ(crowd.positions()[1], before[1]);
      EXPECT_NE(crowd.positions()[2], before[2]);
      const long abandoned = crowd.goals_abandoned();
      for (int t = 1; t < params.stop_patience; ++t) crowd.ComputeVelocities(&blocker, 0.25, rng);
      EXPECT_GT(crowd.goals_abandoned(), abandoned) << "held for more than stop_patience steps: new goal";
    } else {
      for (int i = 0; i < 3; ++i) EXPECT_FALSE(crowd.held(i)) << i;
      EXPECT_EQ(crowd.held_steps(), 0);
    }
  }
}

}  // namespace
}  // namespace socnav::ped
