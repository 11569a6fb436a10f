#include "core/baselines/ros_nav.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/baselines/baselines.h"
#include "core/baselines/orca_policy.h"
#include "core/env/nav_env.h"
#include "core/layout/layout.h"

namespace socnav::baselines {
namespace {

using geom::Vec2;

std::shared_ptr<const layout::Layout> MakeLayout(const std::string& walls, Vec2 start, Vec2 goal) {
  nlohmann::json doc = {
      {"name", "T"}, {"world", {12, 8}}, {"walls", nlohmann::json::parse(walls)},
      {"robot", {{"routes", {{{"start", {{"centre", {start.x(), start.y()}}, {"radius", 0.01}}},
                               {"goal", {{"centre", {goal.x(), goal.y()}}, {"radius", 0.01}}}}}},
                 {"reversible", false}}}};
  auto l = layout::ParseLayout(doc, "test.json");
  EXPECT_TRUE(l.ok()) << l.status().message();
  return l.ok() ? *l : nullptr;
}

struct Episode {
  std::shared_ptr<const env::Scene> scene;
  std::unique_ptr<env::NavEnv> env;
};

Episode Start(std::shared_ptr<const layout::Layout> layout, int max_steps = 300) {
  env::EnvConfig config;
  config.planner = "grid";
  config.planner_clearance = 0.0;
  config.max_steps = max_steps;
  Episode e;
  auto scene = env::BuildScene(layout, config);
  EXPECT_TRUE(scene.ok()) << scene.status().message();
  e.scene = *scene;
  e.env = std::make_unique<env::NavEnv>(e.scene, config);
  Status s = e.env->Reset(1, 0);
  EXPECT_TRUE(s.ok()) << s.message();
  return e;
}

env::Outcome RunEpisode(eval::Policy& policy, env::NavEnv& env) {
  policy.BeginEpisode(env);
  while (!env.Done()) env.Step(policy.Act(env));
  return env.Metrics().outcome;
}

TEST(RosNav, DwaDrivesStraightAtAGoalAhead) {
  auto l = MakeLayout("[]", {2, 4}, {10, 4});
  Episode e = Start(l);
  e.env->PlaceForTest({2, 4}, 0.0, {});
  RosNavPolicy policy;
  policy.BeginEpisode(*e.env);
  env::Action a = policy.Act(*e.env);
  ASSERT_TRUE(policy.LastDwa().valid);
  // From standstill the window allows up to accel_v * 0.25 s = 0.625 m/s: the fastest straight sample wins.
  EXPECT_NEAR(a.v, 0.625, 1e-6);
  EXPECT_LT(std::abs(a.w), 0.06);  // the plan runs along cell centres, 2.5 cm off the robot's line
  ASSERT_FALSE(policy.GlobalPlan().empty());
}

TEST(RosNav, DwaTurnsTowardsAGoalOnTheLeft) {
  auto l = MakeLayout("[]", {6, 1.5}, {6, 6.5});
  Episode e = Start(l);
  e.env->PlaceForTest({6, 1.5}, 0.0, {});  // facing +x, the goal straight to the left (+y)
  RosNavPolicy policy;
  policy.BeginEpisode(*e.env);
  env::Action a = policy.Act(*e.env);
  ASSERT_TRUE(policy.LastDwa().valid);
  EXPECT_GT(a.w, 0.3);  // turns left, close to w_max (0.5)
}

TEST(RosNav, ReachesTheGoalInAnEmptyLayout) {
  auto l = MakeLayout("[]", {1.5, 1.5}, {10, 6.5});
  Episode e = Start(l);
  RosNavPolicy policy;
  EXPECT_EQ(RunEpisode(policy, *e.env), env::Outcome::kSuccess);
  EXPECT_LT(e.env->Metrics().time, 25.0);
}

TEST(RosNav, StopsInFrontOfAGapTooNarrowForItsFootprint) {
  // A wall across x = 6 with a 0.50 m gap: the env's robot (0.36 m wide) fits, the costmap's inscribed
  // radius with a 0.1 m footprint padding (0.28 m) does not. ROS-NAV must not try: no plan, no motion.
  auto l = MakeLayout(R"([{"box": [5.8, 0, 6.2, 3.75]}, {"box": [5.8, 4.25, 6.2, 8]}])", {3, 4}, {9, 4});
  Episode e = Start(l, 120);
  RosNavParams params;
  params.costmap.footprint_padding = 0.1;
  RosNavPolicy policy(params);
  const env::Outcome o = RunEpisode(policy, *e.env);
  EXPECT_EQ(o, env::Outcome::kTimeout);
  EXPECT_LT(e.env->RobotPosition().x(), 5.5);
  EXPECT_TRUE(policy.GlobalPlan().empty());
}

TEST(OrcaRobot, ReachesTheGoalInAnEmptyLayout) {
  auto l = MakeLayout("[]", {1.5, 1.5}, {10, 6.5});
  Episode e = Start(l);
  OrcaPolicy policy;
  EXPECT_EQ(RunEpisode(policy, *e.env), env::Outcome::kSuccess);
}

// Both baselines run whole episodes in generated layouts, whose outlines the ORCA robot reads as given (rooms
// seen from inside, thin interior walls, furniture), with and without pedestrians. What this guards is that the
// episodes run at all under the default (paper) profile: its max_neighbors 0 once handed ORCA an empty
// neighbour cap, corrupting the heap (the binary aborted; ORCA's assert fires in debug builds).
TEST(Baselines, RunEpisodesInGeneratedLayouts) {
  for (const char* name : {"FLAT-500000", "FLAT-500001", "PROC-1000000"}) {
    auto lay = layout::LoadNamed(name);
    ASSERT_TRUE(lay.ok()) << lay.status().message();
    auto scene = env::BuildScene(*lay, env::EnvConfig());
    ASSERT_TRUE(scene.ok()) << scene.status().message();
    for (int peds : {0, 3}) {
      env::NavEnv e(*scene, env::EnvConfig());
      OrcaPolicy orca;
      RosNavPolicy ros;
      for (eval::Policy* policy : std::initializer_list<eval::Policy*>{&orca, &ros}) {
        ASSERT_TRUE(e.Reset(7, peds).ok()) << name;
        const env::Outcome o = RunEpisode(*policy, e);
        EXPECT_NE(o, env::Outcome::kNone) << name << " " << policy->Name() << " " << peds;
      }
    }
  }
}

TEST(Baselines, RegisteredByName) {
  RegisterAll();
  auto ros = eval::MakePolicy({{"type", "baseline"}, {"name", "ros-nav"}, {"params", {{"sim_time", 2.0}}}});
  ASSERT_TRUE(ros.ok()) << ros.status().message();
  EXPECT_EQ((*ros)->Name(), "ros-nav");
  auto orca = eval::MakePolicy({{"type", "baseline"}, {"name", "orca"}});
  ASSERT_TRUE(orca.ok()) << orca.status().message();
  auto bad = eval::MakePolicy({{"type", "baseline"}, {"name", "ros-nav"}, {"params", {{"sim_tim", 2.0}}}});
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("sim_tim"), std::string::npos) << bad.status().message();
}

}  // namespace
}  // namespace socnav::baselines
