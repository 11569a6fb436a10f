// The optimised ROS-NAV path (RosNavParams::reference = false, the default) against the original one: the
// same plans, window costs, local decisions and episodes, on the shipped layouts; and the outcomes of a fixed
// set of evaluation episodes pinned, so that a change of behaviour in either path fails here.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cstring>

#include "core/base/rng.h"
#include "core/baselines/ros_nav.h"
#include "core/env/nav_env.h"
#include "core/eval/episode_seeds.h"
#include "core/layout/layout.h"

namespace socnav::baselines {
namespace {

using geom::Vec2;

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

// A uniform point of the layout's world at least `min_clearance` from every wall.
Vec2 ClearPoint(const layout::Layout& l, Rng& rng, double min_clearance) {
  Vec2 p;
  do {
    p = Vec2(rng.Uniform(l.world_min.x(), l.world_max.x()), rng.Uniform(l.world_min.y(), l.world_max.y()));
  } while (l.grid.ClearanceAt(p) < min_clearance);
  return p;
}

// A fake scan from `at` (`beams` beams of random length in [shortest, 4] m, a random heading) marking the
// costmap round it in place of any earlier marks; the window is re-centred there.
void MarkRandomScan(Costmap* cm, const Vec2& at, Rng& rng, int beams, double shortest) {
  std::vector<float> ranges(beams);
  for (float& r : ranges) r = static_cast<float>(rng.Uniform(shortest, 4.0));
  cm->ClearObstacles();
  cm->UpdateFromScan(at, rng.Uniform(-M_PI, M_PI), ranges, 4.7, 10.0);
  cm->UpdateWindow(at);
}

struct Pinned {
  int episode;
  env::Outcome outcome;
  long steps;
};

void RunLockStep(const std::string& layout_name, int pedestrians, const std::vector<Pinned>& pinned) {
  auto layout = layout::LoadNamed(layout_name);
  ASSERT_TRUE(layout.ok()) << layout.status().message();
  env::EnvConfig config;
  auto scene = env::BuildScene(*layout, config);
  ASSERT_TRUE(scene.ok()) << scene.status().message();
  env::NavEnv env_ref(*scene, config), env_fast(*scene, config);
  RosNavParams ref_params;
  ref_params.reference = true;
  RosNavPolicy ref(ref_params), fast;
  for (const Pinned& p : pinned) {
    const uint64_t seed = eval::EpisodeSeed(1, layout_name, pedestrians, 0, p.episode);
    ASSERT_TRUE(env_ref.Reset(seed, pedestrians).ok());
    ASSERT_TRUE(env_fast.Reset(seed, pedestrians).ok());
    ref.BeginEpisode(env_ref);
    fast.BeginEpisode(env_fast);
    long step = 0;
    while (!env_ref.Done()) {
      ASSERT_FALSE(env_fast.Done()) << "episode " << p.episode << " step " << step;
      const env::Action a = ref.Act(env_ref), b = fast.Act(env_fast);
      ASSERT_TRUE(SameBits(a.v, b.v) && SameBits(a.w, b.w))
          << layout_name << " episode " << p.episode << " step " << step << ": (" << a.v << ", " << a.w << ") vs ("
          << b.v << ", " << b.w << ")";
      ASSERT_EQ(ref.GlobalPlan().size(), fast.GlobalPlan().size()) << "episode " << p.episode << " step " << step;
      for (size_t i = 0; i < ref.GlobalPlan().size(); ++i) ASSERT_EQ(ref.GlobalPlan()[i], fast.GlobalPlan()[i]);
      ASSERT_EQ(ref.GetCostmap()->window_costs(), fast.GetCostmap()->window_costs())
          << "episode " << p.episode << " step " << step;
      ASSERT_EQ(ref.LastDwa().admissible, fast.LastDwa().admissible);
      ASSERT_TRUE(SameBits(ref.LastDwa().cost, fast.LastDwa().cost)) << "episode " << p.episode << " step " << step;
      env_ref.Step(a);
      env_fast.Step(b);
      ++step;
    }
    ASSERT_TRUE(env_fast.Done());
    EXPECT_EQ(env_ref.Metrics().outcome, env_fast.Metrics().outcome);
    EXPECT_TRUE(SameBits(env_ref.Metrics().episode_return, env_fast.Metrics().episode_return));
    // Pinned: what these episodes gave when the optimised path was introduced.
    EXPECT_EQ(std::string(env::OutcomeName(env_fast.Metrics().outcome)), std::string(env::OutcomeName(p.outcome)))
        << layout_name << " episode " << p.episode;
    EXPECT_EQ(env_fast.Metrics().steps, p.steps) << layout_name << " episode " << p.episode;
  }
}

TEST(RosNavEquivalence, WallsHSixPedestrians) {
  RunLockStep("WALLS-H", 6, {{0, env::Outcome::kSuccess, 89}, {4, env::Outcome::kPedestrianCollision, 87}});
}

TEST(RosNavEquivalence, WallsISixteenPedestrians) {
  RunLockStep("WALLS-I", 16, {{2, env::Outcome::kPedestrianCollision, 32}, {3, env::Outcome::kPedestrianCollision, 51},
                              {5, env::Outcome::kTimeout, 500}});
}

// A floor plan from a map (walls traced from an occupancy image, doorways of 0.8-1 m): the same decisions.
TEST(RosNavEquivalence, RealHomeSixPedestrians) {
  RunLockStep("REAL-HOME", 6, {{1, env::Outcome::kSuccess, 93}, {2, env::Outcome::kTimeout, 500},
                                {3, env::Outcome::kSuccess, 103}});
}

// Dijkstra on the static costmap with a window of marks, between random free cells: the same paths.
TEST(RosNavEquivalence, DijkstraMatchesTheReference) {
  for (const char* name : {"WALLS-H", "WALLS-I"}) {
    auto layout = layout::LoadNamed(name);
    ASSERT_TRUE(layout.ok()) << layout.status().message();
    const layout::Layout& l = **layout;
    Costmap cm(l, CostmapParams{});
    Rng rng(7);
    int planned = 0;
    for (int trial = 0; trial < 20; ++trial) {
      const Vec2 a = ClearPoint(l, rng, 0.3), b = ClearPoint(l, rng, 0.3);
      MarkRandomScan(&cm, a, rng, 64, 0.3);  // obstacles marked round the start
      std::vector<Vec2> p_ref, p_fast;
      const bool ok_ref = RosNavPolicy::PlanDijkstraReference(cm, a, b, 50.0, 3.0, &p_ref);
      const bool ok_fast = RosNavPolicy::PlanDijkstra(cm, a, b, 50.0, 3.0, &p_fast);
      ASSERT_EQ(ok_ref, ok_fast) << name << " trial " << trial;
      ASSERT_EQ(p_ref, p_fast) << name << " trial " << trial;
      planned += ok_ref;
      // The window costs of both implementations.
      const std::vector<uint8_t> fast_window = cm.window_costs();
      cm.UpdateWindowReference(a);
      ASSERT_EQ(fast_window, cm.window_costs()) << name << " trial " << trial;
    }
    EXPECT_GT(planned, 5) << name;  // the trials did plan
  }
}

// The goal-directed search against PlanDijkstra: every shipped layout and two generated ones, random
// landmarks, goals and robot cells (the landmark field is reused across a goal's plans, as in an episode),
// windows of marks round the robot: the same answers and paths. Most plans must be the guided search's own.
TEST(RosNavEquivalence, GuidedSearchGivesDijkstrasPaths) {
  int guided = 0, unguided = 0, found = 0, no_path = 0;
  size_t guided_pops = 0;
  for (const char* name : {"WALLS-A", "WALLS-B", "WALLS-C", "WALLS-D", "WALLS-E", "WALLS-F", "WALLS-G", "WALLS-H",
                           "WALLS-I", "CIRCLE", "REAL-HOME", "REAL-MARKET", "PROC-1", "FLAT-1"}) {
    auto layout = layout::LoadNamed(name);
    ASSERT_TRUE(layout.ok()) << name << ": " << layout.status().message();
    const layout::Layout& l = **layout;
    Costmap cm(l, CostmapParams{});
    Rng rng(11);
    for (int goal_trial = 0; goal_trial < 6; ++goal_trial) {
      const Vec2 goal = ClearPoint(l, rng, 0.3);
      GuidedDijkstra search;
      // The landmark: a random cell, or (as in an episode) the first robot cell.
      if (goal_trial % 2) {
        ASSERT_TRUE(search.Prepare(cm, ClearPoint(l, rng, 0.25), goal, 50.0, 3.0)) << name;
      }
      for (int trial = 0; trial < 8; ++trial) {
        // Robot cells down to 0.15 m from a wall: inside the inscribed band, where only the start is entered.
        const Vec2 a = ClearPoint(l, rng, trial % 3 ? 0.25 : 0.15);
        MarkRandomScan(&cm, a, rng, 96, 0.25);
        std::vector<Vec2> p_dijkstra, p_guided;
        const bool ok = RosNavPolicy::PlanDijkstra(cm, a, goal, 50.0, 3.0, &p_dijkstra);
        const GuidedDijkstra::Verdict v = search.Plan(cm, a, goal, 50.0, 3.0, &p_guided);
        if (v == GuidedDijkstra::Verdict::kUnguided) {
          ++unguided;
          continue;
        }
        ++guided;
        if (v == GuidedDijkstra::Verdict::kFound) guided_pops += search.last_pops();
        ASSERT_EQ(ok, v == GuidedDijkstra::Verdict::kFound) << name << " goal " << goal_trial << " trial " << trial;
        ASSERT_EQ(p_dijkstra, p_guided) << name << " goal " << goal_trial << " trial " << trial;
        found += ok;
        no_path += !ok;
      }
    }
  }
  std::printf("guided %d (found %d, no path %d), unguided %d, %.0f cells popped per guided path\n", guided, found,
              no_path, unguided, static_cast<double>(guided_pops) / std::max(1, found));
  EXPECT_GT(found, 350);
  EXPECT_LT(unguided, guided / 20);
}

}  // namespace
}  // namespace socnav::baselines
