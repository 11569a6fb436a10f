#include <gtest/gtest.h>

#include <set>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <memory>

#include "core/env/critic_state.h"
#include "core/env/nav_env.h"
#include "core/env/scene.h"
#include "core/env/vector_env.h"
#include "core/layout/layout.h"
#include "core/ped/crowd.h"
#include "core/plan/planner.h"

namespace socnav::env {
namespace {

std::shared_ptr<const Scene> SceneOf(const std::string& name, const EnvConfig& config = EnvConfig()) {
  auto layout = layout::LoadNamed(name);
  EXPECT_TRUE(layout.ok()) << layout.status().message();
  auto scene = BuildScene(*layout, config);
  EXPECT_TRUE(scene.ok()) << scene.status().message();
  return *scene;
}

// Drives towards the next waypoint: a simple scripted policy.
Action FollowPath(const NavEnv& env) {
  const auto& path = env.Path();
  const geom::Vec2 target = path[std::min<size_t>(env.NextWaypoint() + 1, path.size() - 1)];
  const geom::Vec2 d = target - env.RobotPosition();
  const double err = geom::WrapAngle(std::atan2(d.y(), d.x()) - env.RobotHeading());
  return {std::abs(err) > 0.6 ? 0.0 : 0.8 * std::cos(err), std::clamp(1.5 * err, -0.5, 0.5)};
}

TEST(Pso, HandComputedCase) {
  // Robot r 0.18, pedestrians r 0.3, personal space 0.1: contact distance 0.48, space until 0.58.
  std::vector<geom::Vec2> peds = {{0.53, 0.0}, {0.0, 0.70}, {-0.40, 0.0}};
  // First: overlap 0.58 - 0.53 = 0.05; second: none; third, nearer than touching (possible with the paper's
  // centre collisions): the whole depth, 0.58 - 0.40 = 0.18.
  EXPECT_NEAR(PsoOverlap({0, 0}, 0.18, peds, 0.3, 0.1), 0.05 + 0.0 + 0.18, 1e-12);
}

TEST(NavEnv, ObservationsStayInTheirBounds) {
  std::array<float, kObsDim> lo, hi;
  ObservationBounds(&lo, &hi);
  auto scene = SceneOf("WALLS-H");
  NavEnv env(scene, EnvConfig());
  ASSERT_TRUE(env.Reset(3).ok());
  for (int t = 0; t < 200 && !env.Done(); ++t) {
    for (int i = 0; i < kObsDim; ++i) {
      ASSERT_GE(env.Observation()[i], lo[i]) << i;
      ASSERT_LE(env.Observation()[i], hi[i]) << i;
    }
    env.Step(FollowPath(env));
  }
}

TEST(NavEnv, SameSeedGivesBitIdenticalEpisodes) {
  auto scene = SceneOf("WALLS-H");
  NavEnv a(scene, EnvConfig()), b(scene, EnvConfig());
  ASSERT_TRUE(b.Reset(99).ok());  // a different history must not matter
  for (int t = 0; t < 20 && !b.Done(); ++t) b.Step({0.5, 0.1});
  ASSERT_TRUE(a.Reset(42).ok());
  ASSERT_TRUE(b.Reset(42).ok());
  int steps = 0;
  while (!a.Done()) {
    ASSERT_EQ(0, std::memcmp(a.Observation(), b.Observation(), sizeof(float) * kObsDim)) << "step " << steps;
    const Action act = FollowPath(a);
    StepResult ra = a.Step(act), rb = b.Step(act);
    ASSERT_EQ(ra.reward, rb.reward);
    ASSERT_EQ(a.PedestrianPositions(), b.PedestrianPositions());
    ++steps;
  }
  EXPECT_TRUE(b.Done());
  EXPECT_GT(steps, 5);
}

TEST(NavEnv, ScriptedPolicyReachesTheGoalInAnEmptyCorridor) {
  auto scene = SceneOf("WALLS-A");
  NavEnv env(scene, EnvConfig());
  int success = 0;
  for (uint64_t seed = 0; seed < 10; ++seed) {
    ASSERT_TRUE(env.Reset(seed, 0).ok());
    double ret = 0;
    while (!env.Done()) ret += env.Step(FollowPath(env)).reward;
    if (env.Metrics().outcome == Outcome::kSuccess) {
      ++success;
      // Return = goal + potential over the path (~ its length) + waypoint bonuses - step costs.
      EXPECT_GT(ret, 1.0);
    }
  }
  EXPECT_GE(success, 9);
}

TEST(NavEnv, CollisionsAreClassified) {
  EnvConfig config;
  config.pedestrians.pref_speed = 0.0;  // pedestrians stand where they are placed,
  config.pedestrians.robot_visible = false;  // and do not step aside
  auto scene = SceneOf("WALLS-A", config);
  NavEnv env(scene, config);
  ASSERT_TRUE(env.Reset(1, 0).ok());
  // Drive straight into the corridor wall: sideways to the path.
  geom::Vec2 p = env.RobotPosition();
  env.PlaceForTest(p, M_PI / 2, {});
  StepResult r;
  for (int t = 0; t < 40 && !env.Done(); ++t) r = env.Step({1.0, 0.0});
  EXPECT_EQ(r.outcome, Outcome::kObstacleCollision);
  EXPECT_TRUE(r.terminated);
  EXPECT_FALSE(r.truncated);
  // A pedestrian right ahead of the robot.
  ASSERT_TRUE(env.Reset(2, 0).ok());
  p = env.RobotPosition();
  const double h = env.RobotHeading();
  env.PlaceForTest(p, h, {p + 0.6 * geom::Vec2(std::cos(h), std::sin(h))});
  for (int t = 0; t < 10 && !env.Done(); ++t) r = env.Step({1.0, 0.0});
  EXPECT_EQ(r.outcome, Outcome::kPedestrianCollision);
  EXPECT_EQ(env.Metrics().outcome, Outcome::kPedestrianCollision);
}

TEST(NavEnv, WaypointWindowAdvancesPastADetour) {
  auto scene = SceneOf("WALLS-A");
  NavEnv env(scene, EnvConfig());
  ASSERT_TRUE(env.Reset(4, 0).ok());
  const auto& path = env.Path();
  ASSERT_GE(path.size(), 6u);
  // Put the robot level with waypoint 3 but 0.6 m to its side (outside the 0.5 m reach): the window moves on.
  const geom::Vec2 along = (path[4] - path[3]).normalized();
  const geom::Vec2 side(-along.y(), along.x());
  env.PlaceForTest(path[3] + 0.6 * side + 0.05 * along, std::atan2(along.y(), along.x()), {});
  ASSERT_EQ(env.Step({0.0, 0.0}).outcome, Outcome::kNone);
  EXPECT_GE(env.NextWaypoint(), 4);
  // Within reach of waypoint 5 of the window: the window starts after it.
  env.PlaceForTest(path[5] + 0.3 * side, std::atan2(along.y(), along.x()), {});
  env.Step({0.0, 0.0});
  EXPECT_EQ(env.NextWaypoint(), 6);
}

// A path that leaves a room through a door and turns back along the room's wall on the other side: from next
// to the door, inside the room, the robot is within 1.5 m of the door's far waypoint and level with the leg
// after it. "near" skips the door, so the window's first waypoint lies behind the wall (a timeout of a
// T1+PROC+FLAT policy in this validation apartment, from this episode seed); "in_sight" keeps the door.
TEST(NavEnv, WaypointSkipInSightKeepsTheDoorBehindAWall) {
  EnvConfig near_config, sight_config;
  sight_config.waypoint_skip = "in_sight";
  auto near_scene = SceneOf("FLAT-500016", near_config);
  auto sight_scene = SceneOf("FLAT-500016", sight_config);
  NavEnv near(near_scene, near_config), sight(sight_scene, sight_config);
  const uint64_t seed = 12927982624176228812ull;
  ASSERT_TRUE(near.Reset(seed, 0).ok());
  ASSERT_TRUE(sight.Reset(seed, 0).ok());
  ASSERT_EQ(near.Path(), sight.Path());
  const auto& path = near.Path();
  ASSERT_GE(path.size(), 5u);
  // Where the robot stood after three steps of that episode, 0.5 m from the door's near waypoint.
  const geom::Vec2 pos(9.327, 9.098);
  const layout::Grid& grid = near_scene->layout->grid;
  ASSERT_FALSE(plan::SegmentClear(grid, pos, path[3], 1e-3)) << "waypoint 3 is meant to lie behind a wall";
  ASSERT_TRUE(plan::SegmentClear(grid, pos, path[2], 1e-3)) << "waypoint 2 is meant to be in sight";
  near.PlaceForTest(pos, 128.2 * M_PI / 180.0, {});
  sight.PlaceForTest(pos, 128.2 * M_PI / 180.0, {});
  ASSERT_EQ(near.Step({0.0, 0.0}).outcome, Outcome::kNone);
  ASSERT_EQ(sight.Step({0.0, 0.0}).outcome, Outcome::kNone);
  EXPECT_EQ(near.NextWaypoint(), 3);
  EXPECT_LE(sight.NextWaypoint(), 2);
  // Through the door, the window moves on under both.
  for (NavEnv* env : {&near, &sight}) {
    env->PlaceForTest(path[2], std::atan2(path[3].y() - path[2].y(), path[3].x() - path[2].x()), {});
    env->Step({0.0, 0.0});
    EXPECT_EQ(env->NextWaypoint(), 3);
  }
}

// The default reads back as before (absent from the configuration JSON); a bad value is named.
TEST(EnvConfig, WaypointSkipRoundTripsAndNamesBadValues) {
  EXPECT_EQ(EnvConfig().ToJson().count("waypoint_skip"), 0u);
  auto r = EnvConfig::FromJson(nlohmann::json::parse(R"({"waypoint_skip": "in_sight"})"));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->waypoint_skip, "in_sight");
  auto back = EnvConfig::FromJson(r->ToJson());
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->waypoint_skip, "in_sight");
  auto bad = EnvConfig::FromJson(nlohmann::json::parse(R"({"waypoint_skip": "always"})"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("waypoint_skip: 'always' is not one of near, in_sight"), std::string::npos)
      << bad.status().message();
}

// planner_narrow "widened" changes only the paths that fell back to the tight clearance (the preferred plan
// timed out at a 1.2 m door, or a door is narrower than it allows): some in WALLS-H, all in the apartments.
// Their waypoints keep the tight clearance and lie further off walls than before.
TEST(NavEnv, WidenedNarrowPathsKeepOffWallsWhereTheyFellBack) {
  EnvConfig widened;
  widened.planner_narrow = "widened";
  EXPECT_EQ(EnvConfig().ToJson().count("planner_narrow"), 0u);  // runs before the option read as they did
  auto round = EnvConfig::FromJson(widened.ToJson());
  ASSERT_TRUE(round.ok()) << round.status().message();
  EXPECT_EQ(round->planner_narrow, "widened");
  // name, fewest and most of 100 paths changed: WALLS-A's preferred plans all succeed; some of WALLS-H's time
  // out at its doors; FLAT-1's doors are narrower than the preferred clearance passes.
  struct Case { const char* name; int min_changed, max_changed; };
  for (const Case& c : {Case{"WALLS-A", 0, 0}, Case{"WALLS-H", 1, 49}, Case{"FLAT-1", 90, 100}}) {
    auto scene = SceneOf(c.name);
    const auto& grid = scene->layout->grid;
    NavEnv a(scene, EnvConfig()), b(scene, widened);
    int changed = 0;
    double sum_a = 0, sum_b = 0;  // waypoint clearances, up to the preferred one
    for (uint64_t seed = 0; seed < 100; ++seed) {
      ASSERT_TRUE(a.Reset(seed, 0).ok() && b.Reset(seed, 0).ok());
      ASSERT_EQ(a.Goal(), b.Goal());
      if (a.Path() == b.Path()) continue;
      ++changed;
      for (const auto& p : a.Path()) sum_a += std::min(grid.ClearanceAt(p), 0.48);
      for (const auto& p : b.Path()) sum_b += std::min(grid.ClearanceAt(p), 0.48);
      for (size_t i = 1; i + 1 < b.Path().size(); ++i) {
        EXPECT_GE(grid.ClearanceAt(b.Path()[i]), 0.18 + 0.05) << c.name << " seed " << seed << " waypoint " << i;
      }
    }
    EXPECT_GE(changed, c.min_changed) << c.name;
    EXPECT_LE(changed, c.max_changed) << c.name;
    if (changed > 0) { EXPECT_GT(sum_b, sum_a * 1.03) << c.name; }
  }
}

TEST(NavEnv, TimeoutIsTruncationNotTermination) {
  EnvConfig config;
  config.max_steps = 5;
  auto scene = SceneOf("WALLS-A", config);
  NavEnv env(scene, config);
  ASSERT_TRUE(env.Reset(1, 0).ok());
  StepResult r;
  while (!env.Done()) r = env.Step({0.0, 0.0});
  EXPECT_TRUE(r.truncated);
  EXPECT_FALSE(r.terminated);
  EXPECT_EQ(env.Metrics().outcome, Outcome::kTimeout);
  EXPECT_EQ(env.Metrics().steps, 5);
}

TEST(Layouts, EveryShippedLayoutHasAPlannedPathFor100Episodes) {
  for (const std::string& name : layout::LayoutNames()) {
    auto scene = SceneOf(name);
    NavEnv env(scene, EnvConfig());
    for (uint64_t seed = 0; seed < 100; ++seed) {
      Status s = env.Reset(1000 + seed);
      ASSERT_TRUE(s.ok()) << name << ": " << s.message();
      EXPECT_GE(env.Path().size(), 2u);
      EXPECT_LT((env.Path().back() - env.Goal()).norm(), 1e-9);
      EXPECT_EQ(static_cast<int>(env.PedestrianPositions().size()), env.Layout().default_pedestrians);
    }
  }
}

// Every RRT-Connect implementation plans the same robot paths, so a reset through any of them is the same
// episode: path, pedestrians and first observation (in REAL-HOME every plan falls back to the tight
// clearance at its narrow doors).
TEST(NavEnv, ResetsAreTheSameThroughEveryRrtConnect) {
  for (const char* name : {"WALLS-H", "REAL-HOME", "FLAT-3"}) {
    auto scene = SceneOf(name);
    NavEnv own(scene, EnvConfig()), stock(scene, EnvConfig()), reference(scene, EnvConfig());
    stock.SetResetPlanner(plan::RrtPath::kReference);  // OMPL's planner, the env's own caches
    reference.SetReferenceReset(true);
    for (uint64_t seed = 0; seed < 25; ++seed) {
      for (NavEnv* env : {&own, &stock, &reference}) ASSERT_TRUE(env->Reset(500 + seed).ok()) << name;
      for (const NavEnv* env : {&stock, &reference}) {
        ASSERT_EQ(env->Path(), own.Path()) << name << " seed " << seed;
        ASSERT_EQ(env->PedestrianPositions(), own.PedestrianPositions()) << name << " seed " << seed;
        ASSERT_EQ(0, std::memcmp(env->Observation(), own.Observation(), sizeof(float) * kObsDim)) << name;
      }
    }
    // Back to the default: the same episodes again.
    reference.SetResetPlanner(plan::RrtPath::kOwn);
    ASSERT_TRUE(reference.Reset(500).ok() && own.Reset(500).ok());
    EXPECT_EQ(reference.Path(), own.Path());
  }
}

// The pedestrian model alone (as NavEnv runs it), without a robot that could block a corridor.
TEST(Pedestrians, CourteousCrowdOf16InWallsIKeepsMoving) {
  auto scene = SceneOf("WALLS-I");
  const auto& l = *scene->layout;
  EnvConfig config;
  ASSERT_TRUE(ApplyPedestrianProfile("courteous", &config.pedestrians).ok());
  ped::Crowd crowd(l, scene->router, scene->obstacles, CrowdParamsOf(config));
  Rng rng(5);
  ASSERT_TRUE(crowd.Spawn(16, geom::Vec2(-100, -100), 0.0, rng).ok());
  double min_wall = 1e9, min_gap = 1e9;
  for (int t = 0; t < 2000; ++t) {
    crowd.ComputeVelocities(nullptr, 0.25, rng);
    crowd.Advance(0.25);
    const auto& pos = crowd.positions();
    for (int i = 0; i < 16; ++i) {
      min_wall = std::min(min_wall, l.Clearance(pos[i]));
      for (int j = 0; j < i; ++j) min_gap = std::min(min_gap, (pos[i] - pos[j]).norm());
    }
  }
  // In 500 s every pedestrian reaches goal after goal (a permanent deadlock would hold one for ever), goals are
  // mostly reached rather than abandoned in jams, no one walks into a wall, and pedestrians do not pass through
  // each other (dense crowds may squeeze, never cross).
  for (int i = 0; i < 16; ++i) EXPECT_GE(crowd.arrivals()[i], 5) << "pedestrian " << i;
  EXPECT_LT(crowd.goals_abandoned(), crowd.goals_reached() / 4);
  EXPECT_GT(min_wall, 0.3 - 0.02);
  EXPECT_GT(min_gap, 0.3);
}

// The paper's pedestrians hold (stop) rather than back off, and jams are cleared by new goals: traffic never
// dies out, nobody walks into a wall, held pedestrians stand, and they do not walk through each other.
TEST(Pedestrians, PaperCrowdOf16InWallsIHoldsButKeepsMoving) {
  auto scene = SceneOf("WALLS-I");
  const auto& l = *scene->layout;
  const EnvConfig config;
  ped::Crowd crowd(l, scene->router, scene->obstacles, CrowdParamsOf(config));
  Rng rng(5);
  ASSERT_TRUE(crowd.Spawn(16, geom::Vec2(-100, -100), 0.0, rng).ok());
  double min_wall = 1e9, min_gap = 1e9;
  for (int t = 0; t < 2000; ++t) {
    const std::vector<geom::Vec2> before = crowd.positions();
    crowd.ComputeVelocities(nullptr, 0.25, rng);
    crowd.Advance(0.25);
    const auto& pos = crowd.positions();
    for (int i = 0; i < 16; ++i) {
      if (crowd.held(i)) {
        ASSERT_EQ(pos[i], before[i]);
        ASSERT_EQ(crowd.velocities()[i], geom::Vec2::Zero());
      }
      min_wall = std::min(min_wall, l.Clearance(pos[i]));
      for (int j = 0; j < i; ++j) min_gap = std::min(min_gap, (pos[i] - pos[j]).norm());
    }
  }
  int moving = 0;
  for (int i = 0; i < 16; ++i) moving += crowd.arrivals()[i] >= 1;
  EXPECT_EQ(moving, 16) << "every pedestrian reaches a goal in 500 s";
  EXPECT_GT(crowd.goals_reached(), 16 * 4);
  EXPECT_GT(crowd.held_steps(), 0) << "dense two-way traffic makes pedestrians stop";
  EXPECT_GT(crowd.goals_abandoned(), 0) << "pedestrians held for 20 steps take new goals";
  EXPECT_GT(min_wall, 0.3 - 0.02);
  EXPECT_GT(min_gap, 0.2) << "pedestrians squeeze in jams but never walk through each other";
}

// The paper's pedestrians see the robot as a participant ORCA agent that will do its half of every avoidance
// (and whose ORCA velocity says it is dodging): a robot that stands still is walked into, which courteous
// pedestrians never do. Measured: WALLS-C, 4 pedestrians, 40 episodes: 25 hit under paper, 0 courteous.
TEST(Pedestrians, PaperPedestriansWalkIntoARobotThatDoesNotDoItsHalf) {
  auto scene = SceneOf("WALLS-C");
  for (const char* profile : {"paper", "courteous"}) {
    EnvConfig config;
    ASSERT_TRUE(ApplyPedestrianProfile(profile, &config.pedestrians).ok());
    NavEnv env(scene, config);
    int hit = 0;
    for (int k = 0; k < 20; ++k) {
      ASSERT_TRUE(env.Reset(500 + k, 4).ok());
      StepResult r;
      while (!env.Done()) r = env.Step({0.0, 0.0});
      hit += r.outcome == Outcome::kPedestrianCollision;
    }
    if (std::string(profile) == "paper") {
      EXPECT_GE(hit, 3) << "pedestrians expect the robot to step aside";
    } else {
      EXPECT_EQ(hit, 0);
    }
  }
}

// CrowdNav's humans (the paper's circle-crossing domain) walk at 1 m/s and react to the robot; with
// CrowdNav's own default, robot_visible false, the crowd moves the same whatever the robot does.
TEST(Pedestrians, CrowdNavHumansWalkAtOneMetrePerSecondAndSeeTheRobotUnlessMadeBlind) {
  auto scene = SceneOf("CIRCLE");
  for (const bool visible : {true, false}) {
    EnvConfig config;
    ASSERT_TRUE(ApplyPedestrianProfile("crowdnav", &config.pedestrians).ok());
    config.pedestrians.robot_visible = visible;
    NavEnv still(scene, config), driving(scene, config);
    ASSERT_TRUE(still.Reset(77, 5).ok());
    ASSERT_TRUE(driving.Reset(77, 5).ok());
    double max_speed = 0.0, max_diff = 0.0;
    for (int t = 0; t < 40 && !still.Done() && !driving.Done(); ++t) {
      const std::vector<geom::Vec2> before = still.PedestrianPositions();
      still.Step({0.0, 0.0});
      // The driving robot heads for the circle's centre, where the humans cross.
      const geom::Vec2 to_centre = geom::Vec2(10.0, 10.0) - driving.RobotPosition();
      const double turn = std::remainder(std::atan2(to_centre.y(), to_centre.x()) - driving.RobotHeading(), 2 * M_PI);
      driving.Step({1.0, std::clamp(2.0 * turn, -0.5, 0.5)});
      // An episode's last step (the driving robot may run into a human) ends it before the humans move.
      if (still.Done() || driving.Done()) break;
      const auto& a = still.PedestrianPositions();
      const auto& b = driving.PedestrianPositions();
      for (size_t i = 0; i < a.size(); ++i) {
        max_speed = std::max(max_speed, (a[i] - before[i]).norm() / config.dt);
        max_diff = std::max(max_diff, (a[i] - b[i]).norm());
      }
    }
    EXPECT_LE(max_speed, 1.0 + 1e-9);
    EXPECT_GT(max_speed, 0.9);
    if (visible) {
      EXPECT_GT(max_diff, 0.01) << "the humans see the robot";
    } else {
      EXPECT_EQ(max_diff, 0.0) << "the robot changed a blind crowd's motion";
    }
  }
}

// Courteous pedestrians see the robot and give way to it: one that stands still in the richest layout, in
// the middle of their routes, is never walked into (with plain ORCA and a 0.05 m margin it was, in 12 of 100
// episodes).
TEST(Pedestrians, CourteousNeverWalkIntoARobotStandingStill) {
  auto scene = SceneOf("WALLS-H");
  EnvConfig config;
  ASSERT_TRUE(ApplyPedestrianProfile("courteous", &config.pedestrians).ok());
  NavEnv env(scene, config);
  int steps = 0;
  for (int k = 0; k < 40; ++k) {
    ASSERT_TRUE(env.Reset(1000 + k, 12).ok());
    StepResult r;
    while (!env.Done()) r = env.Step({0.0, 0.0}), ++steps;
    EXPECT_EQ(r.outcome, Outcome::kTimeout) << "episode " << k << ": " << OutcomeName(r.outcome);
  }
  EXPECT_EQ(steps, 40 * config.max_steps);
}

TEST(VectorEnv, SlotEpisodesDoNotDependOnTheNumberOfEnvs) {
  std::vector<std::shared_ptr<const Scene>> set = {SceneOf("WALLS-A"), SceneOf("WALLS-B"), SceneOf("WALLS-F")};
  VectorEnv two(set, 2, EnvConfig(), 7), four(set, 4, EnvConfig(), 7);
  ASSERT_TRUE(two.Reset().ok());
  ASSERT_TRUE(four.Reset().ok());
  int finished = 0;
  for (int t = 0; t < 600; ++t) {
    std::vector<Action> a2, a4;
    for (int i = 0; i < 4; ++i) {
      const Action act = FollowPath(four.Env(i));
      a4.push_back(act);
      if (i < 2) a2.push_back(act);
    }
    ASSERT_TRUE(two.Step(a2).ok());
    ASSERT_TRUE(four.Step(a4).ok());
    for (int i = 0; i < 2; ++i) {
      ASSERT_EQ(0, std::memcmp(two.Observation(i), four.Observation(i), sizeof(float) * kObsDim));
      ASSERT_EQ(two.LastResult(i).reward, four.LastResult(i).reward);
      if (two.Finished(i)) ++finished;
    }
  }
  EXPECT_GT(finished, 2);  // auto-reset happened along the way
}

TEST(LayoutSampler, UniformIsTheIndexDrawAndFailuresFollowTheRates) {
  LayoutSampler uniform(3, LayoutSampling::kUniform);
  Rng a(4), b(4);
  for (int i = 0; i < 100; ++i) {
    uniform.Record(i % 3, false);  // kept nothing
    ASSERT_EQ(uniform.Draw(a), static_cast<int>(b.Index(3)));
  }
  EXPECT_EQ(uniform.failure_rates(), std::vector<double>(3, 1.0));
  // Layout 0 always succeeds, 1 always fails, 2 half the time: the rates approach 0, 1 and 0.5, and the draws
  // the weights 0.1 + rate.
  LayoutSampler failures(3, LayoutSampling::kFailures);
  for (int i = 0; i < 2000; ++i) {
    failures.Record(0, true);
    failures.Record(1, false);
    failures.Record(2, i % 2 == 0);
  }
  EXPECT_NEAR(failures.failure_rates()[0], 0.0, 1e-6);
  EXPECT_NEAR(failures.failure_rates()[1], 1.0, 1e-6);
  EXPECT_NEAR(failures.failure_rates()[2], 0.5, 0.02);
  int counts[3] = {0, 0, 0};
  Rng r(9);
  for (int i = 0; i < 20000; ++i) ++counts[failures.Draw(r)];
  const double total = 0.1 + 1.1 + 0.6;
  EXPECT_NEAR(counts[0] / 20000.0, 0.1 / total, 0.01);
  EXPECT_NEAR(counts[1] / 20000.0, 1.1 / total, 0.015);
  EXPECT_NEAR(counts[2] / 20000.0, 0.6 / total, 0.015);
  // The average's weight: at 0.02 ten failures move a rate from 0 to 1 - 0.98^10 = 0.18, at 0.2 to 0.89.
  LayoutSampler slow(1, LayoutSampling::kFailures), fast(1, LayoutSampling::kFailures, 0.2);
  for (int i = 0; i < 2000; ++i) slow.Record(0, true), fast.Record(0, true);
  for (int i = 0; i < 10; ++i) slow.Record(0, false), fast.Record(0, false);
  EXPECT_NEAR(slow.failure_rates()[0], 1.0 - std::pow(0.98, 10), 1e-6);
  EXPECT_NEAR(fast.failure_rates()[0], 1.0 - std::pow(0.8, 10), 1e-6);
  LayoutSampling m;
  EXPECT_TRUE(ParseLayoutSampling("failures", &m) && m == LayoutSampling::kFailures);
  EXPECT_FALSE(ParseLayoutSampling("failure", &m));
}

// A policy that crashes in WALLS-F (full speed ahead into the first wall) and follows its path in WALLS-A:
// counted once the rates have settled, "failures" gives WALLS-F clearly more of the episodes than "uniform"
// (which draws the two alike).
TEST(VectorEnv, FailureSamplingDrawsTheFailingLayoutMore) {
  std::vector<std::shared_ptr<const Scene>> set = {SceneOf("WALLS-A"), SceneOf("WALLS-F")};
  double share[2] = {0, 0};
  for (const LayoutSampling mode : {LayoutSampling::kUniform, LayoutSampling::kFailures}) {
    VectorEnv v(set, 4, EnvConfig(), 5, mode);
    ASSERT_TRUE(v.Reset().ok());
    int episodes[2] = {0, 0};  // WALLS-A, WALLS-F
    for (int t = 0; t < 8000; ++t) {
      std::vector<Action> acts;
      for (int i = 0; i < v.size(); ++i) {
        acts.push_back(v.Env(i).Layout().name == "WALLS-F" ? Action{1.0, 0.0} : FollowPath(v.Env(i)));
      }
      std::vector<bool> in_f;
      for (int i = 0; i < v.size(); ++i) in_f.push_back(v.Env(i).Layout().name == "WALLS-F");
      ASSERT_TRUE(v.Step(acts).ok());
      for (int i = 0; i < v.size(); ++i) {
        if (t >= 3000 && v.Finished(i)) ++episodes[in_f[i] ? 1 : 0];
      }
    }
    share[mode == LayoutSampling::kFailures] = static_cast<double>(episodes[1]) / (episodes[0] + episodes[1]);
    if (mode == LayoutSampling::kFailures) {
      EXPECT_GT(v.sampler().failure_rates()[1], 0.95);
      EXPECT_LT(v.sampler().failure_rates()[0], 0.6);
    }
  }
  EXPECT_NEAR(share[0], 0.5, 0.1);
  EXPECT_GT(share[1], share[0] + 0.15) << "uniform " << share[0] << ", failures " << share[1];
}

TEST(VectorEnv, SavedStateResumesTheSameEpisodes) {
  for (const LayoutSampling mode : {LayoutSampling::kUniform, LayoutSampling::kFailures}) {
    std::vector<std::shared_ptr<const Scene>> set = {SceneOf("WALLS-A"), SceneOf("WALLS-F")};
    VectorEnv a(set, 3, EnvConfig(), 11, mode);
    ASSERT_TRUE(a.Reset().ok());
    auto drive = [](VectorEnv& v) {
      std::vector<Action> acts;
      for (int i = 0; i < v.size(); ++i) acts.push_back(FollowPath(v.Env(i)));
      return acts;
    };
    for (int t = 0; t < 70; ++t) ASSERT_TRUE(a.Step(drive(a)).ok());
    const nlohmann::json state = nlohmann::json::parse(a.SaveState().dump());
    VectorEnv b(set, 3, EnvConfig(), 11, mode);
    ASSERT_TRUE(b.LoadState(state).ok());
    for (int t = 0; t < 300; ++t) {
      const auto acts = drive(a);
      ASSERT_TRUE(a.Step(acts).ok());
      ASSERT_TRUE(b.Step(acts).ok());
      for (int i = 0; i < 3; ++i) {
        ASSERT_EQ(0, std::memcmp(a.Observation(i), b.Observation(i), sizeof(float) * kObsDim));
      }
    }
    EXPECT_EQ(a.sampler().failure_rates(), b.sampler().failure_rates());
  }
}

// Failure restarts: after a collision the slot replays the same episode to 8 steps before it; its observation
// is the one the episode had there (a NavEnv replaying the seed and actions by hand agrees bit for bit), the two
// observations before it are kept for the lidar history, the restarted episode does not move the layout's failure
// rate, and a state saved mid-restart resumes exactly. With probability 0 a collision is followed by a new draw.
TEST(VectorEnv, FailureRestartsReplayTheEpisodeToBeforeTheCollision) {
  std::vector<std::shared_ptr<const Scene>> set = {SceneOf("WALLS-A")};
  VectorEnv v(set, 1, EnvConfig(), 13, LayoutSampling::kFailures);
  VectorEnv fresh(set, 1, EnvConfig(), 13, LayoutSampling::kFailures);
  v.SetFailureRestarts(1.0, 8, 2);
  ASSERT_TRUE(v.Reset().ok());
  ASSERT_TRUE(fresh.Reset().ok());
  {
    // A failure rate below 1, so that a failed episode recorded would move it.
    nlohmann::json state = v.SaveState();
    state["failure_rates"] = {0.5};
    ASSERT_TRUE(v.LoadState(state).ok());
  }
  Rng rng(5);
  auto wander = [&] { return Action{rng.Uniform(0.3, 1.0), rng.Uniform(-0.5, 0.5)}; };
  std::vector<Action> episode;  // slot 0's actions since its episode began
  int restarts = 0, restarted_finishes = 0, lockstep = 0;
  std::unique_ptr<VectorEnv> resumed;
  for (int t = 0; t < 3000 && (restarts < 3 || restarted_finishes < 2 || lockstep < 100); ++t) {
    const Action a = wander();
    const uint64_t seed = v.Env(0).EpisodeSeed();
    const std::vector<double> rates = v.sampler().failure_rates();
    const bool was_restart = v.Restarted(0);
    ASSERT_TRUE(v.Step({a}).ok());
    episode.push_back(a);
    if (resumed) {
      ASSERT_TRUE(resumed->Step({a}).ok());
      ASSERT_EQ(0, std::memcmp(resumed->Observation(0), v.Observation(0), sizeof(float) * kObsDim)) << t;
      ASSERT_EQ(resumed->Restarted(0), v.Restarted(0)) << t;
      ++lockstep;
    }
    const EpisodeMetrics* m = v.Finished(0);
    if (!m) continue;
    EXPECT_EQ(v.FinishedRestarted(0), was_restart);
    if (was_restart) {
      ++restarted_finishes;
      EXPECT_EQ(v.sampler().failure_rates(), rates) << "a restarted episode moved the failure rate";
    }
    const bool collision = m->outcome == Outcome::kObstacleCollision || m->outcome == Outcome::kPedestrianCollision;
    ASSERT_EQ(v.Restarted(0), collision);
    if (!collision) {
      episode.clear();
      continue;
    }
    ++restarts;
    ASSERT_EQ(v.Env(0).EpisodeSeed(), seed);
    const size_t back = episode.size() > 8 ? episode.size() - 8 : 0;
    NavEnv replay(set[0], EnvConfig());
    ASSERT_TRUE(replay.Reset(seed).ok());
    std::vector<std::vector<float>> seen;
    for (size_t k = 0; k < back; ++k) {
      seen.emplace_back(replay.Observation(), replay.Observation() + kObsDim);
      replay.Step(episode[k]);
    }
    ASSERT_EQ(0, std::memcmp(replay.Observation(), v.Observation(0), sizeof(float) * kObsDim));
    EXPECT_EQ(v.Env(0).Metrics().steps, static_cast<int>(back));
    const auto& past = v.RestartPast(0);
    ASSERT_EQ(past.size(), std::min<size_t>(2, back));
    for (size_t k = 0; k < past.size(); ++k) EXPECT_EQ(past[k], seen[back - past.size() + k]) << k;
    episode.resize(back);
    if (!resumed && back > 0) {
      // Saved mid-restart: a VectorEnv loading the state goes on as this one does, restarts included.
      resumed = std::make_unique<VectorEnv>(set, 1, EnvConfig(), 13, LayoutSampling::kFailures);
      resumed->SetFailureRestarts(1.0, 8, 2);
      ASSERT_TRUE(resumed->LoadState(nlohmann::json::parse(v.SaveState().dump())).ok());
      EXPECT_TRUE(resumed->Restarted(0));
      EXPECT_EQ(resumed->RestartedEpisodes(), v.RestartedEpisodes());
    }
  }
  EXPECT_GE(restarts, 3);
  EXPECT_GE(restarted_finishes, 2);
  EXPECT_GE(lockstep, 100);
  EXPECT_EQ(v.RestartedEpisodes(), restarts);

  // Probability 0: the same drive meets its collisions with new episodes.
  Rng rng0(5);
  int collisions = 0;
  for (int t = 0; t < 600; ++t) {
    const uint64_t seed = fresh.Env(0).EpisodeSeed();
    ASSERT_TRUE(fresh.Step({{rng0.Uniform(0.3, 1.0), rng0.Uniform(-0.5, 0.5)}}).ok());
    EXPECT_FALSE(fresh.Restarted(0));
    if (const EpisodeMetrics* m = fresh.Finished(0); m && m->outcome == Outcome::kObstacleCollision) {
      ++collisions;
      EXPECT_NE(fresh.Env(0).EpisodeSeed(), seed);
      EXPECT_EQ(fresh.Env(0).Metrics().steps, 0);
    }
  }
  EXPECT_GT(collisions, 0);
  EXPECT_EQ(fresh.RestartedEpisodes(), 0);
}

TEST(EnvConfig, BadOverridesNameTheField) {
  auto r = EnvConfig::FromJson(nlohmann::json::parse(R"({"reward": {"potental": 1}})"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("env.reward.potental"), std::string::npos) << r.status().message();
  r = EnvConfig::FromJson(nlohmann::json::parse(R"({"robot": {"radius": -1}})"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("robot.radius"), std::string::npos) << r.status().message();
  r = EnvConfig::FromJson(nlohmann::json::parse(R"({"max_step": 3})"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("env.max_step"), std::string::npos) << r.status().message();
  r = EnvConfig::FromJson(nlohmann::json::parse(R"({"planner_narrow": "wide"})"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("planner_narrow: 'wide' is not one of tight, widened"), std::string::npos)
      << r.status().message();
  r = EnvConfig::FromJson(nlohmann::json::parse(R"({"reward": {"potential": 0.5}, "max_steps": 300})"));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->max_steps, 300);
  EXPECT_EQ(r->reward.potential, 0.5);
}

TEST(EnvConfig, ProfilesSetThePedestrianModelAndSingleFieldsOverrideThem) {
  const EnvConfig paper;
  EXPECT_EQ(paper.pedestrians.profile, "paper");
  EXPECT_EQ(paper.pedestrians.robot_agent, "participant");
  EXPECT_EQ(paper.pedestrians.collision, "centre");
  EXPECT_EQ(paper.pedestrians.neighbor_dist, 5.0);
  EXPECT_EQ(paper.pedestrians.time_horizon, 2.0);
  EXPECT_EQ(paper.pedestrians.max_neighbors, 0);
  EXPECT_NEAR(paper.pedestrians.backoff_angle, 135.0 * M_PI / 180.0, 1e-12);
  EXPECT_NEAR(paper.robot.radius + paper.pedestrians.robot_margin, paper.pedestrians.radius, 1e-12)
      << "the robot enters ORCA with a pedestrian's radius";
  auto r = EnvConfig::FromJson(nlohmann::json::parse(R"({"pedestrians": {"robot_margin": 0.2, "profile": "courteous"}})"));
  ASSERT_TRUE(r.ok()) << r.status().message();
  EXPECT_EQ(r->pedestrians.profile, "courteous");
  EXPECT_EQ(r->pedestrians.robot_agent, "unsteered");
  EXPECT_EQ(r->pedestrians.collision, "contact");
  EXPECT_EQ(r->pedestrians.robot_responsibility, 1.0);
  EXPECT_TRUE(r->pedestrians.robot_hard);
  EXPECT_EQ(r->pedestrians.robot_margin, 0.2) << "a field beside the profile overrides it, whatever the key order";
  // The JSON round trip keeps the profile and every field.
  auto back = EnvConfig::FromJson(r->ToJson());
  ASSERT_TRUE(back.ok()) << back.status().message();
  EXPECT_EQ(back->ToJson(), r->ToJson());
  for (const char* bad : {R"({"pedestrians": {"profile": "polite"}})", R"({"pedestrians": {"profile": 1}})",
                          R"({"pedestrians": {"collision": "near"}})", R"({"pedestrians": {"robot_agent": "x"}})"}) {
    auto e = EnvConfig::FromJson(nlohmann::json::parse(bad));
    ASSERT_FALSE(e.ok()) << bad;
    EXPECT_NE(e.status().message().find("pedestrians."), std::string::npos) << e.status().message();
  }
}

// The paper's collision rule: a pedestrian counts when the centres come within 0.3 m, so bodies may touch
// (0.48 m) without a collision; the courteous profile's rule is the contact.
TEST(NavEnv, CentreCollisionsLetBodiesTouchContactCollisionsDoNot) {
  for (const char* rule : {"centre", "contact"}) {
    EnvConfig config;
    config.pedestrians.collision = rule;
    config.pedestrians.pref_speed = 0.0;  // pedestrians stand where they are placed
    config.pedestrians.robot_visible = false;
    auto scene = SceneOf("WALLS-A", config);
    NavEnv env(scene, config);
    ASSERT_TRUE(env.Reset(2, 0).ok());
    const geom::Vec2 p = env.RobotPosition();
    const double h = env.RobotHeading();
    const geom::Vec2 ahead(std::cos(h), std::sin(h));
    env.PlaceForTest(p, h, {p + 0.42 * ahead});  // bodies overlap by 0.06 m
    StepResult r = env.Step({0.0, 0.0});
    if (std::string(rule) == "contact") {
      EXPECT_EQ(r.outcome, Outcome::kPedestrianCollision);
      continue;
    }
    EXPECT_EQ(r.outcome, Outcome::kNone) << "touching is not a centre collision";
    EXPECT_GT(env.Metrics().pso_cm, 100 * (0.58 - 0.42) - 1e-6) << "the whole depth counts in PSO";
    for (int t = 0; t < 10 && !env.Done(); ++t) r = env.Step({0.5, 0.0});
    EXPECT_EQ(r.outcome, Outcome::kPedestrianCollision);
  }
}

// A range of pedestrian counts drawn up to each layout's own maximum (train.pedestrians_fit "layout"): WALLS-A
// (pedestrians.max 4) draws 3 or 4 from [3, 6], an apartment all of 3-6; without the setting WALLS-A's draw of
// 5 or 6 is the usual error.
TEST(NavEnv, PedestriansUpToTheLayoutsMaximum) {
  EnvConfig c;
  c.pedestrians_min = 3;
  c.pedestrians_max = 6;
  c.pedestrians_up_to_layout = true;
  for (const auto& [name, most] : {std::pair<std::string, int>{"WALLS-A", 4}, {"FLAT-3", 6}}) {
    NavEnv env(SceneOf(name, c), c);
    std::set<size_t> seen;
    for (uint64_t seed = 1; seed <= 60; ++seed) {
      ASSERT_TRUE(env.Reset(seed).ok()) << name << " seed " << seed;
      seen.insert(env.PedestrianPositions().size());
    }
    EXPECT_EQ(*seen.begin(), 3u) << name;
    EXPECT_EQ(*seen.rbegin(), static_cast<size_t>(most)) << name;
    EXPECT_EQ(seen.size(), static_cast<size_t>(most - 2)) << name << ": every count of the range is drawn";
  }
  c.pedestrians_up_to_layout = false;
  NavEnv plain(SceneOf("WALLS-A", c), c);
  int errors = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    Status s = plain.Reset(seed);
    if (!s.ok()) {
      ++errors;
      EXPECT_NE(s.message().find("exceeds the 4 that WALLS-A allows"), std::string::npos) << s.message();
    }
  }
  EXPECT_GT(errors, 0);
}

// An episode whose pedestrians cannot be placed is drawn again by VectorEnv (a new layout and seed from the
// slot's generator) rather than ending the run; the redraws are counted.
TEST(VectorEnv, EpisodesThatCannotBeSetUpAreDrawnAgain) {
  EnvConfig c;
  c.pedestrians_min = 1;
  c.pedestrians_max = 6;
  // WALLS-A holds 4: a draw of 5 or 6 there fails to set up, WALLS-F's draws do not.
  std::vector<std::shared_ptr<const Scene>> set = {SceneOf("WALLS-A", c), SceneOf("WALLS-F", c)};
  VectorEnv vec(set, 4, c, 3);
  ASSERT_TRUE(vec.Reset().ok());
  for (int t = 0; t < 400; ++t) {
    std::vector<Action> a;
    for (int i = 0; i < vec.size(); ++i) a.push_back(FollowPath(vec.Env(i)));
    ASSERT_TRUE(vec.Step(a).ok()) << "step " << t;
  }
  EXPECT_GT(vec.RedrawnEpisodes(), 0);
  for (int i = 0; i < vec.size(); ++i) {
    const NavEnv& e = vec.Env(i);
    EXPECT_LE(static_cast<int>(e.PedestrianPositions().size()), e.Layout().max_pedestrians);
  }
  // The count is part of the state, so a resumed run reports the redraws of the whole run.
  VectorEnv resumed(set, 4, c, 3);
  ASSERT_TRUE(resumed.LoadState(nlohmann::json::parse(vec.SaveState().dump())).ok());
  EXPECT_EQ(resumed.RedrawnEpisodes(), vec.RedrawnEpisodes());
}

TEST(NavEnv, TooManyPedestriansIsAClearError) {
  auto scene = SceneOf("WALLS-A");
  NavEnv env(scene, EnvConfig());
  Status s = env.Reset(1, 60);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("pedestrians"), std::string::npos) << s.message();
}

// The critics' state (sac.critic_pedestrians): the nearest pedestrians first, in the robot's frame, the slots
// beyond the crowd zero; once the crowd walks, their velocities turned into that frame.
TEST(CriticState, NearestPedestriansFirstInTheRobotFrame) {
  EnvConfig config;
  auto scene = SceneOf("WALLS-A", config);
  NavEnv env(scene, config);
  ASSERT_TRUE(env.Reset(3, 0).ok());
  const geom::Vec2 p = env.RobotPosition();
  // Heading +90 deg: the robot's x axis is the world's +y, its y axis (left) the world's -x.
  env.PlaceForTest(p, M_PI / 2, {p + geom::Vec2(0.0, 2.0), p + geom::Vec2(-1.0, 0.0), p + geom::Vec2(30.0, 0.0)});
  ASSERT_EQ(CriticState::Dim(4), 22);
  std::array<float, 22> c;
  c.fill(-7.0f);
  CriticState::Write(env, 4, c.data());
  EXPECT_FLOAT_EQ(c[0], 0.0f);  // standing still
  EXPECT_FLOAT_EQ(c[1], 0.0f);
  // Nearest: 1 m to the world's -x, i.e. 1 m to the robot's left.
  EXPECT_FLOAT_EQ(c[2], 1.0f);
  EXPECT_NEAR(c[3], 0.0f, 1e-6);
  EXPECT_NEAR(c[4], 1.0f / 5.0f, 1e-6);
  // Next: 2 m ahead.
  EXPECT_FLOAT_EQ(c[7], 1.0f);
  EXPECT_NEAR(c[8], 2.0f / 5.0f, 1e-6);
  EXPECT_NEAR(c[9], 0.0f, 1e-6);
  // 30 m to the world's +x is 30 m to the robot's right, clipped at 10 m.
  EXPECT_FLOAT_EQ(c[12], 1.0f);
  EXPECT_NEAR(c[13], 0.0f, 1e-6);
  EXPECT_FLOAT_EQ(c[14], -2.0f);
  // Pedestrians placed for a test stand still; the fourth slot is empty.
  for (int k : {5, 6, 10, 11, 15, 16, 17, 18, 19, 20, 21}) EXPECT_FLOAT_EQ(c[k], 0.0f) << k;
  // Two slots take the two nearest.
  std::array<float, 12> two;
  CriticState::Write(env, 2, two.data());
  EXPECT_TRUE(std::equal(two.begin(), two.end(), c.begin()));
  // The crowd reflected in the robot's heading axis (the world's x = p.x line) gives the mirrored state
  // (sac.mirror): the y of every slot negated, the order kept; twice is the identity.
  env.PlaceForTest(p, M_PI / 2, {p + geom::Vec2(0.0, 2.0), p + geom::Vec2(1.0, 0.0), p + geom::Vec2(-30.0, 0.0)});
  std::array<float, 22> reflected;
  CriticState::Write(env, 4, reflected.data());
  std::array<float, 22> mirrored = c;
  CriticState::Mirror(mirrored.data(), 4);
  for (int k = 0; k < 22; ++k) EXPECT_NEAR(mirrored[k], reflected[k], 1e-6) << k;
  EXPECT_FLOAT_EQ(mirrored[4], -1.0f / 5.0f);
  CriticState::Mirror(mirrored.data(), 4);
  EXPECT_TRUE(mirrored == c);

  // A walking crowd and a moving robot.
  ASSERT_TRUE(env.Reset(5, 3).ok());
  for (int t = 0; t < 8; ++t) env.Step({0.6, 0.3});
  std::array<float, 17> w;
  CriticState::Write(env, 3, w.data());
  EXPECT_NEAR(w[0], env.RobotV() / config.robot.v_max, 1e-6);
  EXPECT_NEAR(w[1], env.RobotW() / config.robot.w_max, 1e-6);
  EXPECT_GT(w[0], 0.3f);
  const double h = env.RobotHeading();
  double last = -1.0;
  bool moving = false;
  int matched = 0;
  // A slot's position and velocity in the world frame.
  auto to_world = [&](const float* slot) {
    auto turn = [&](double x, double y) {
      return geom::Vec2(std::cos(h) * x - std::sin(h) * y, std::sin(h) * x + std::cos(h) * y);
    };
    const geom::Vec2 position = env.RobotPosition() + turn(slot[1] * 5.0, slot[2] * 5.0);
    return std::make_pair(position, turn(slot[3] * 2.0, slot[4] * 2.0));
  };
  for (int j = 0; j < 3; ++j) {
    const float* slot = &w[2 + 5 * j];
    ASSERT_EQ(slot[0], 1.0f);
    if (std::abs(slot[1]) == 2.0f || std::abs(slot[2]) == 2.0f) continue;  // clipped: over 10 m away
    ++matched;
    // Turn the slot back into the world: it is one of the pedestrians, with its velocity.
    const geom::Vec2 rel(slot[1] * 5.0, slot[2] * 5.0);
    const auto [world, wvel] = to_world(slot);
    int match = -1;
    for (size_t i = 0; i < env.PedestrianPositions().size(); ++i) {
      if ((env.PedestrianPositions()[i] - world).norm() < 1e-4) match = static_cast<int>(i);
    }
    ASSERT_GE(match, 0) << "slot " << j;
    EXPECT_LT((env.PedestrianVelocities()[match] - wvel).norm(), 1e-4) << "slot " << j;
    moving = moving || wvel.norm() > 0.1;
    EXPECT_GE(rel.norm(), last) << "slot " << j << " is nearer than the one before";
    last = rel.norm();
  }
  EXPECT_GE(matched, 1);
  EXPECT_TRUE(moving);

  // The walking crowd's state mirrored is the state of that crowd reflected in the robot's heading axis: every
  // slot turned back into the world is a pedestrian's reflection, with the reflection of its velocity, and the
  // robot turns the other way.
  std::array<float, 17> wm = w;
  CriticState::Mirror(wm.data(), 3);
  EXPECT_NEAR(wm[0], w[0], 1e-6);
  EXPECT_NEAR(wm[1], -env.RobotW() / config.robot.w_max, 1e-6);
  const geom::Vec2 axis(std::cos(h), std::sin(h));
  auto reflect = [&](const geom::Vec2& v) { return 2.0 * v.dot(axis) * axis - v; };  // a vector, in the axis
  bool turning = false;
  for (int j = 0; j < 3; ++j) {
    const float* slot = &wm[2 + 5 * j];
    if (std::abs(slot[1]) == 2.0f || std::abs(slot[2]) == 2.0f) continue;
    const auto [world, wvel] = to_world(slot);
    int match = -1;
    for (size_t i = 0; i < env.PedestrianPositions().size(); ++i) {
      const geom::Vec2 image = env.RobotPosition() + reflect(env.PedestrianPositions()[i] - env.RobotPosition());
      if ((image - world).norm() < 1e-4) match = static_cast<int>(i);
    }
    ASSERT_GE(match, 0) << "mirrored slot " << j << " is no pedestrian's reflection";
    EXPECT_LT((reflect(env.PedestrianVelocities()[match]) - wvel).norm(), 1e-4) << "mirrored slot " << j;
    turning = turning || std::abs(slot[4]) > 0.01f;
  }
  EXPECT_TRUE(turning) << "no pedestrian moves across the robot's heading: vy is not checked";
}

// VectorEnv keeps the critics' state of the state an episode ended in, before its auto-reset.
TEST(CriticState, VectorEnvKeepsTheFinalStateOfAnEndedEpisode) {
  EnvConfig config;
  auto scene = SceneOf("WALLS-A", config);
  VectorEnv vec({scene}, 1, config, 21);
  ASSERT_TRUE(vec.Reset().ok());
  EXPECT_EQ(vec.FinalCriticState(0), nullptr);
  vec.SetCriticPedestrians(2);
  for (int t = 0; t < 400; ++t) {
    ASSERT_TRUE(vec.Step({{1.0, 0.0}}).ok());
    std::array<float, 12> now;
    CriticState::Write(vec.Env(0), 2, now.data());
    const float* final_state = vec.FinalCriticState(0);
    ASSERT_NE(final_state, nullptr);
    if (vec.Finished(0) == nullptr) {
      EXPECT_TRUE(std::equal(now.begin(), now.end(), final_state)) << "step " << t;
      continue;
    }
    // The episode ended (driving straight on): the final state is not the new episode's first one.
    EXPECT_FALSE(std::equal(now.begin(), now.end(), final_state));
    EXPECT_FLOAT_EQ(now[0], 0.0f);  // a new episode starts at rest
    EXPECT_GT(final_state[0], 0.5f);  // the ended one was driving at speed
    return;
  }
  FAIL() << "no episode ended in 400 steps";
}

}  // namespace
}  // namespace socnav::env
