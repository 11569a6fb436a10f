#include "core/ped/orca.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <iostream>
#include <limits>
#include <vector>

namespace socnav::ped {
namespace {

using geom::Polygon;
using geom::Vec2;

constexpr double kDt = 0.25;         // s
constexpr double kRadius = 0.3;      // m
constexpr double kMaxSpeed = 2.0;    // m/s
constexpr double kPrefSpeed = 2.0;   // m/s
constexpr double kTolerance = 1e-3;  // m

// A counter-clockwise axis-aligned box.
Polygon Box(double x0, double y0, double x1, double y1) { return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}}; }

OrcaAgent MakeAgent(const Vec2& position) {
  OrcaAgent a;
  a.position = position;
  a.radius = kRadius;
  a.max_speed = kMaxSpeed;
  return a;
}

// Towards the goal at the preferred speed, slowing so as not to overshoot it within one step.
Vec2 PrefVelocity(const Vec2& position, const Vec2& goal) {
  const Vec2 to_goal = goal - position;
  const double dist = to_goal.norm();
  if (dist < 1e-9) return Vec2::Zero();
  return to_goal / dist * std::min(kPrefSpeed, dist / kDt);
}

struct Outcome {
  double min_gap = std::numeric_limits<double>::infinity();        // m: centre distance - radii, all pairs
  double min_clearance = std::numeric_limits<double>::infinity();  // m: centre-to-wall distance - radius
  double max_speed = 0.0;                                          // m/s, of any computed velocity
  std::vector<double> arrival_time;                                // s, first time within 0.2 m; < 0 never
  std::vector<Vec2> final_positions;
  std::vector<std::vector<Vec2>> paths;                            // positions after every step
};

void Measure(const std::vector<OrcaAgent>& agents, const std::vector<Polygon>& walls, Outcome* out) {
  for (size_t i = 0; i < agents.size(); ++i) {
    for (size_t j = i + 1; j < agents.size(); ++j) {
      const double dist = (agents[i].position - agents[j].position).norm();
      const double gap = dist - agents[i].radius - agents[j].radius;
      out->min_gap = std::min(out->min_gap, gap);
    }
    for (const Polygon& wall : walls) {
      for (size_t k = 0; k < wall.size(); ++k) {
        const double d = geom::DistanceToSegment(agents[i].position, wall[k], wall[(k + 1) % wall.size()]);
        out->min_clearance = std::min(out->min_clearance, d - agents[i].radius);
      }
    }
  }
}

// Steps the steered agents towards their goals for `seconds`; unsteered agents keep their velocity.
Outcome Simulate(std::vector<OrcaAgent> agents, const std::vector<Vec2>& goals,
                 const std::vector<Polygon>& walls, double seconds, const OrcaParams& params = OrcaParams()) {
  const OrcaObstacles obstacles(walls);
  Outcome out;
  out.arrival_time.assign(agents.size(), -1.0);
  out.paths.resize(agents.size());
  Measure(agents, walls, &out);
  std::vector<Vec2> velocities;
  const int steps = static_cast<int>(std::lround(seconds / kDt));
  for (int step = 1; step <= steps; ++step) {
    for (size_t i = 0; i < agents.size(); ++i) {
      if (agents[i].steered) agents[i].pref_velocity = PrefVelocity(agents[i].position, goals[i]);
    }
    ComputeOrcaVelocities(agents, obstacles, params, kDt, &velocities);
    for (size_t i = 0; i < agents.size(); ++i) {
      out.max_speed = std::max(out.max_speed, velocities[i].norm());
      agents[i].velocity = velocities[i];
      agents[i].position += velocities[i] * kDt;
      out.paths[i].push_back(agents[i].position);
      if (out.arrival_time[i] < 0.0 && (agents[i].position - goals[i]).norm() <= 0.2) {
        out.arrival_time[i] = step * kDt;
      }
    }
    Measure(agents, walls, &out);
  }
  for (const OrcaAgent& a : agents) out.final_positions.push_back(a.position);
  return out;
}

void ExpectAllArrived(const Outcome& out, const std::vector<Vec2>& goals) {
  for (size_t i = 0; i < goals.size(); ++i) {
    EXPECT_GE(out.arrival_time[i], 0.0) << "agent " << i << " never reached its goal";
    EXPECT_LE((out.final_positions[i] - goals[i]).norm(), 0.2) << "agent " << i << " is not at its goal";
  }
}

TEST(OrcaObstacles, ReversesClockwisePolygonsAndMarksConcaveCorners) {
  // An L shape given clockwise: after reversal, the inner corner (1, 1) is the only concave vertex.
  const Polygon l_clockwise = {{0, 0}, {0, 2}, {1, 2}, {1, 1}, {2, 1}, {2, 0}};
  const OrcaObstacles obstacles({l_clockwise, {{5, 5}, {6, 5}}, {{7, 7}, {7, 7}}});
  ASSERT_EQ(obstacles.num_edges(), 8u);
  EXPECT_EQ(obstacles.num_dropped(), 1u);
  int concave = 0;
  for (int i = 0; i < 6; ++i) {
    const auto& v = obstacles.vertices()[i];
    const auto& next = obstacles.vertices()[v.next];
    EXPECT_EQ(obstacles.vertices()[v.next].prev, i);
    EXPECT_NEAR((v.point + v.length * v.unit_dir - next.point).norm(), 0.0, 1e-12);
    // Counter-clockwise now: the interior (here the point (0.5, 0.5)) is left of the first edge.
    if (!v.convex) {
      ++concave;
      EXPECT_EQ(v.point, Vec2(1, 1));
    }
  }
  EXPECT_EQ(concave, 1);
  const auto& v0 = obstacles.vertices()[0];
  EXPECT_GT(geom::Cross(v0.unit_dir, Vec2(0.5, 0.5) - v0.point), 0.0);
  // The thin wall: two convex ends pointing at each other.
  const auto& w0 = obstacles.vertices()[6];
  const auto& w1 = obstacles.vertices()[7];
  EXPECT_TRUE(w0.convex && w1.convex);
  EXPECT_EQ(w0.next, 7);
  EXPECT_EQ(w1.next, 6);
  EXPECT_EQ(w0.unit_dir, -w1.unit_dir);
}

TEST(OrcaParams, ValidateNamesTheBadField) {
  EXPECT_TRUE(OrcaParams().Validate().ok());
  OrcaParams p;
  p.time_horizon_obst = 0.0;
  const Status s = p.Validate();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("time_horizon_obst"), std::string::npos);
  p = OrcaParams();
  p.max_neighbors = 0;
  EXPECT_FALSE(p.Validate().ok());
}

TEST(Orca, UnobstructedAgentTakesItsPreferredVelocity) {
  std::vector<OrcaAgent> agents = {MakeAgent({0, 0}), MakeAgent({20, 20})};
  agents[0].pref_velocity = Vec2(1.5, -0.5);
  agents[1].pref_velocity = Vec2(3.0, 4.0);  // faster than max_speed: clamped to the speed disc
  std::vector<Vec2> v;
  ComputeOrcaVelocities(agents, OrcaObstacles(), OrcaParams(), kDt, &v);
  ASSERT_EQ(v.size(), 2u);
  EXPECT_NEAR((v[0] - Vec2(1.5, -0.5)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((v[1] - Vec2(1.2, 1.6)).norm(), 0.0, 1e-12);
}

class HeadOn : public ::testing::TestWithParam<double> {};

TEST_P(HeadOn, InOpenSpaceNeverOverlapAndBothArrive) {
  const double offset = GetParam();
  const std::vector<OrcaAgent> agents = {MakeAgent({-4, 0}), MakeAgent({4, offset})};
  const std::vector<Vec2> goals = {{4, offset}, {-4, 0}};
  const Outcome out = Simulate(agents, goals, {}, 60.0);
  EXPECT_GE(out.min_gap, -kTolerance);
  EXPECT_LE(out.max_speed, kMaxSpeed + 1e-9);
  ExpectAllArrived(out, goals);
  // They had to step aside: somewhere on the way, agent 0 left the line between the starts.
  double max_lateral = 0.0;
  for (const Vec2& p : out.paths[0]) max_lateral = std::max(max_lateral, std::abs(p.y()));
  EXPECT_GT(max_lateral, 0.2);
}

TEST_P(HeadOn, InCorridorNeverOverlapNorTouchWallsAndBothArrive) {
  const double offset = GetParam();
  // 2 m wide corridor between two long solid walls.
  const std::vector<Polygon> walls = {Box(-12, 1, 12, 1.5), Box(-12, -1.5, 12, -1)};
  const std::vector<OrcaAgent> agents = {MakeAgent({-4, 0}), MakeAgent({4, offset})};
  const std::vector<Vec2> goals = {{4, offset}, {-4, 0}};
  const Outcome out = Simulate(agents, goals, walls, 60.0);
  EXPECT_GE(out.min_gap, -kTolerance);
  EXPECT_GE(out.min_clearance, -kTolerance);
  ExpectAllArrived(out, goals);
}

INSTANTIATE_TEST_SUITE_P(Offsets, HeadOn, ::testing::Values(0.0, 1e-3));

struct WallCase {
  const char* name;
  Polygon wall;  // between x = 1 and x = 1.5 or on x = 1, spanning y in [-2, 2]
};

class StraightAtWall : public ::testing::TestWithParam<WallCase> {};

TEST_P(StraightAtWall, AgentNeverCrossesIt) {
  const Polygon& wall = GetParam().wall;
  for (double y : {0.0, 0.7, 1.9}) {
    const Outcome out = Simulate({MakeAgent({-3, y})}, {{4, y}}, {wall}, 30.0);
    EXPECT_GE(out.min_clearance, -kTolerance) << "start y " << y;
    for (const Vec2& p : out.paths[0]) {
      // Going round the end of the wall is allowed; going through it is not.
      if (std::abs(p.y()) < 2.0) {
        ASSERT_LT(p.x(), 1.0) << "start y " << y;
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, StraightAtWall,
                         ::testing::Values(WallCase{"Box", Box(1, -2, 1.5, 2)},
                                           WallCase{"ClockwiseBox", {{1, -2}, {1, 2}, {1.5, 2}, {1.5, -2}}},
                                           WallCase{"ThinWall", {{1, -2}, {1, 2}}}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Orca, AgentHeadingIntoConcaveCornerStaysOut) {
  // An L-shaped solid: the agent aims at the inner corner from inside the notch.
  const Polygon l_shape = {{0, 0}, {3, 0}, {3, 1}, {1, 1}, {1, 3}, {0, 3}};
  const Outcome out = Simulate({MakeAgent({3, 3})}, {{0.5, 0.5}}, {l_shape}, 20.0);
  EXPECT_GE(out.min_clearance, -kTolerance);
}

TEST(Orca, UnsteeredAgentKeepsItsVelocityAndSteeredOneAvoidsIt) {
  OrcaAgent robot = MakeAgent({4, 0});
  robot.steered = false;
  robot.velocity = Vec2(-1.0, 0.0);
  robot.pref_velocity = Vec2(0.3, 0.3);  // ignored for an unsteered agent
  for (double responsibility : {0.5, 1.0}) {
    OrcaParams params;
    params.unsteered_responsibility = responsibility;
    const Outcome out = Simulate({MakeAgent({-4, 0}), robot}, {{4, 0}, {0, 0}}, {}, 20.0, params);
    EXPECT_GE(out.min_gap, -kTolerance) << "responsibility " << responsibility;
    ExpectAllArrived(Outcome{out.min_gap, out.min_clearance, out.max_speed, {out.arrival_time[0]},
                             {out.final_positions[0]}, {}},
                     {{4, 0}});
    // The robot went exactly where its velocity took it.
    Vec2 p = robot.position;
    for (const Vec2& q : out.paths[1]) {
      p += robot.velocity * kDt;
      ASSERT_EQ(q, p);
    }
  }
  // And directly: the output is the robot's velocity, bitwise.
  std::vector<OrcaAgent> agents = {MakeAgent({-1, 0}), robot};
  agents[0].pref_velocity = Vec2(2, 0);
  agents[0].velocity = Vec2(2, 0);
  std::vector<Vec2> v;
  ComputeOrcaVelocities(agents, OrcaObstacles(), OrcaParams(), kDt, &v);
  EXPECT_EQ(v[1], robot.velocity);
  EXPECT_GT(std::abs(v[0].y()), 0.1);  // the steered agent turns aside
}

// A pedestrian in a corridor too narrow to pass, between a standing robot ahead and a pedestrian rushing at
// it from behind: no velocity keeps clear of both. Plain ORCA relaxes both half-planes and moves the squeezed
// pedestrian into the robot; with unsteered_hard it keeps clear of the robot and gives on the other side.
TEST(Orca, UnsteeredHardKeepsASqueezedAgentOutOfTheUnsteeredOne) {
  const std::vector<Polygon> walls = {{{-5, 0.35}, {5, 0.35}}, {{-5, -0.35}, {5, -0.35}}};
  const OrcaObstacles obstacles(walls);
  OrcaAgent robot = MakeAgent({0.65, 0});
  robot.radius = 0.33;
  robot.steered = false;
  OrcaAgent squeezed = MakeAgent({0, 0});
  squeezed.pref_velocity = Vec2(2, 0);
  OrcaAgent rushing = MakeAgent({-0.62, 0});
  rushing.velocity = Vec2(2, 0);
  rushing.pref_velocity = Vec2(2, 0);
  const std::vector<OrcaAgent> agents = {squeezed, rushing, robot};
  const double contact = squeezed.radius + robot.radius;
  for (bool hard : {false, true}) {
    OrcaParams params;
    params.unsteered_responsibility = 1.0;
    params.unsteered_hard = hard;
    std::vector<Vec2> v;
    ComputeOrcaVelocities(agents, obstacles, params, kDt, &v);
    const double gap = (squeezed.position + v[0] * kDt - robot.position).norm() - contact;
    if (hard) {
      EXPECT_GE(gap, -kTolerance);
    } else {
      EXPECT_LT(gap, -0.01) << "plain ORCA no longer squeezes the agent into the robot: the case tests nothing";
    }
    EXPECT_LE(std::abs(v[0].y()), 0.1);  // stays within the corridor
  }
}

TEST(Orca, CoincidentAgentsArePushedApartNotTheSameWay) {
  // Two agents on the same spot with the same (zero) velocity, and a third elsewhere: the pair must get
  // velocities that separate them, whichever order they come in.
  for (bool swap : {false, true}) {
    std::vector<OrcaAgent> agents = {MakeAgent(Vec2(1.0, 2.0)), MakeAgent(Vec2(1.0, 2.0)), MakeAgent(Vec2(6.0, 2.0))};
    if (swap) std::swap(agents[0], agents[2]);
    const int p = swap ? 2 : 0;
    std::vector<Vec2> v;
    ComputeOrcaVelocities(agents, OrcaObstacles(), OrcaParams(), kDt, &v);
    const Vec2 gap_after = (agents[p].position + kDt * v[p]) - (agents[1].position + kDt * v[1]);
    EXPECT_GT(gap_after.norm(), 0.1) << "swap " << swap << ": v = " << v[p].transpose() << " / " << v[1].transpose();
    EXPECT_LT(v[p].dot(v[1]), 0.0) << "pushed the same way";
  }
}

TEST(Orca, ResultDoesNotDependOnAgentOrder) {
  const OrcaObstacles obstacles({Box(-1, 2, 1, 2.5), {{-3, -2}, {-3, 1}}});
  std::vector<OrcaAgent> agents;
  // A mix of spread-out, crowded (overlapping, over-constrained) and symmetric agents, one unsteered.
  const Vec2 positions[] = {{0, 0},   {0.5, 0},  {0.25, 0.4}, {0.25, -0.4}, {2, 1}, {-2, 1},
                            {0, 1.5}, {-2.5, 0}, {3, -3},     {-3, 3},      {0.3, 0.1}};
  for (int k = 0; k < 11; ++k) {
    OrcaAgent a = MakeAgent(positions[k]);
    a.velocity = Vec2(std::cos(1.3 * k), std::sin(0.7 * k)) * 1.5;
    a.pref_velocity = -a.position.normalized() * 2.0;
    if (a.position.norm() < 1e-9) a.pref_velocity = Vec2(0, 2);
    a.radius = 0.3 + 0.02 * (k % 3);
    a.steered = k != 6;
    agents.push_back(a);
  }
  for (int max_neighbors : {10, 3}) {
    OrcaParams params;
    params.max_neighbors = max_neighbors;
    std::vector<Vec2> reference;
    ComputeOrcaVelocities(agents, obstacles, params, kDt, &reference);
    for (const Vec2& v : reference) ASSERT_LE(v.norm(), kMaxSpeed + 1e-9);
    std::vector<int> perm(agents.size());
    for (int shuffle = 0; shuffle < 5; ++shuffle) {
      for (size_t i = 0; i < perm.size(); ++i) {
        perm[i] = static_cast<int>((i * 7 + shuffle * 3) % perm.size());
      }
      if (shuffle == 4) std::reverse(perm.begin(), perm.end());
      std::vector<OrcaAgent> permuted;
      for (int p : perm) permuted.push_back(agents[p]);
      std::vector<Vec2> v;
      ComputeOrcaVelocities(permuted, obstacles, params, kDt, &v);
      for (size_t i = 0; i < perm.size(); ++i) {
        EXPECT_EQ(std::memcmp(v[i].data(), reference[perm[i]].data(), sizeof(double) * 2), 0)
            << "max_neighbors " << max_neighbors << " shuffle " << shuffle << " agent " << perm[i];
      }
    }
  }
}

TEST(Orca, CrowdOnCircleSwapsToAntipodesWithoutOverlap) {
  constexpr int kAgents = 12;
  constexpr double kCircle = 6.0;  // m
  std::vector<OrcaAgent> agents;
  std::vector<Vec2> goals;
  for (int k = 0; k < kAgents; ++k) {
    // Millimetre offsets: on an exactly symmetric circle all agents reach a ring round the centre at the
    // same moment and wait there for good, an equilibrium of ORCA (RVO2's examples perturb for this).
    const double angle = 2.0 * M_PI * k / kAgents;
    const Vec2 offset = 1e-3 * Vec2((k * 7) % 5 - 2, (k * 3) % 4 - 1.5);
    const Vec2 p = kCircle * Vec2(std::cos(angle), std::sin(angle)) + offset;
    agents.push_back(MakeAgent(p));
    goals.push_back(-p);
  }
  const Outcome out = Simulate(agents, goals, {}, 60.0);
  EXPECT_GE(out.min_gap, -kTolerance);
  EXPECT_LE(out.max_speed, kMaxSpeed + 1e-9);
  ExpectAllArrived(out, goals);
}

// Not a benchmark: prints rough figures, asserts only that the velocities stay in bounds.
TEST(OrcaTiming, PrintsMicrosecondsPerCall) {
  // A 20 x 20 m room (4 wall boxes) with 6 box obstacles: 40 edges.
  std::vector<Polygon> walls = {Box(-10, -10.5, 10, -10), Box(-10, 10, 10, 10.5), Box(-10.5, -10, -10, 10),
                                Box(10, -10, 10.5, 10)};
  for (const Vec2& c : {Vec2(-4, 3), Vec2(4, 3), Vec2(0, -4), Vec2(-5, -6), Vec2(5, -6), Vec2(0, 6)}) {
    walls.push_back(Box(c.x() - 0.7, c.y() - 0.5, c.x() + 0.7, c.y() + 0.5));
  }
  const OrcaObstacles obstacles(walls);
  ASSERT_EQ(obstacles.num_edges(), 40u);
  for (int n : {6, 16}) {
    std::vector<OrcaAgent> agents;
    std::vector<Vec2> goals;
    for (int k = 0; k < n; ++k) {
      const double angle = 2.0 * M_PI * k / n + 0.1;
      agents.push_back(MakeAgent(8.0 * Vec2(std::cos(angle), std::sin(angle))));
      goals.push_back(-agents.back().position);
    }
    std::vector<Vec2> v;
    double seconds = 0.0;
    long calls = 0;
    constexpr int kRepeats = 20;
    for (int step = 0; step < 240; ++step) {
      for (int k = 0; k < n; ++k) {
        if ((agents[k].position - goals[k]).norm() < 0.3) goals[k] = -goals[k];
        agents[k].pref_velocity = PrefVelocity(agents[k].position, goals[k]);
      }
      const auto t0 = std::chrono::steady_clock::now();
      for (int r = 0; r < kRepeats; ++r) ComputeOrcaVelocities(agents, obstacles, OrcaParams(), kDt, &v);
      seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      calls += kRepeats;
      for (int k = 0; k < n; ++k) {
        ASSERT_LE(v[k].norm(), kMaxSpeed + 1e-9);
        agents[k].velocity = v[k];
        agents[k].position += v[k] * kDt;
      }
    }
    std::cout << "ComputeOrcaVelocities, " << n << " agents, 40 edges: " << 1e6 * seconds / calls
              << " us per call\n";
  }
}

}  // namespace
}  // namespace socnav::ped
