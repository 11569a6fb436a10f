#include "core/layout/layout.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <queue>
#include <random>

#include <unistd.h>

#include "core/layout/free_fraction_test_util.h"
#include "core/layout/svg.h"

namespace socnav::layout {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

TEST(Layout, ParsesMinimalCorridor) {
  auto doc = nlohmann::json::parse(R"({
    "name": "T", "world": [10, 4],
    "walls": [{"box": [0, 0, 10, 1]}, {"box": [0, 3, 10, 4]}],
    "robot": {"routes": [{"start": {"centre": [1, 2], "radius": 0.3}, "goal": {"centre": [9, 2], "radius": 0.3}}]}
  })");
  auto l = ParseLayout(doc, "t.json");
  ASSERT_TRUE(l.ok()) << l.status().message();
  EXPECT_NEAR((*l)->Clearance({5, 2}), 1.0, 1e-9);
  EXPECT_LT((*l)->Clearance({5, 0.5}), 0.0);
  EXPECT_NEAR((*l)->grid.ClearanceAt({5, 2}), 1.0, 0.06);
}

// ---- The shipped layouts ----

const std::vector<std::string> kShipped = {"CIRCLE",  "WALLS-A", "WALLS-B", "WALLS-C", "WALLS-D",
                                           "WALLS-E", "WALLS-F", "WALLS-G", "WALLS-H", "WALLS-I"};

// Clearance skips the inside test of obstacles whose bounding box lies away from the point: on every shipped
// layout and a few generated ones, the same value, bit for bit, as testing every obstacle, on random points
// and on points at the obstacles' vertices and box edges; and ClearOf agrees with it at every clearance.
TEST(ShippedLayouts, ClearanceWithObstacleBoxesIsTheFullTestsAndClearOfAgrees) {
  std::vector<std::string> names = LayoutNames();
  for (const char* g : {"PROC-1", "PROC-7", "FLAT-3", "FLAT-12"}) names.push_back(g);
  for (const auto& name : names) {
    auto l = LoadNamed(name);
    ASSERT_TRUE(l.ok()) << name << ": " << l.status().message();
    ASSERT_EQ((*l)->obstacle_bounds.size(), (*l)->obstacles.size()) << name;
    Layout unbounded = **l;
    unbounded.obstacle_bounds.clear();
    std::mt19937_64 gen(7);
    std::uniform_real_distribution<double> ux((*l)->world_min.x() - 0.5, (*l)->world_max.x() + 0.5);
    std::uniform_real_distribution<double> uy((*l)->world_min.y() - 0.5, (*l)->world_max.y() + 0.5);
    std::vector<Vec2> points;
    for (int i = 0; i < 3000; ++i) points.emplace_back(ux(gen), uy(gen));
    for (size_t k = 0; k < (*l)->obstacles.size() && k < 200; ++k) {
      const auto& b = (*l)->obstacle_bounds[k];
      for (const Vec2& v : (*l)->obstacles[k]) points.push_back(v);
      points.emplace_back(b.lo.x(), 0.5 * (b.lo.y() + b.hi.y()));
      points.emplace_back(b.hi.x(), 0.5 * (b.lo.y() + b.hi.y()));
      points.emplace_back(0.5 * (b.lo.x() + b.hi.x()), b.lo.y());
      points.emplace_back(0.5 * (b.lo.x() + b.hi.x()), b.hi.y());
    }
    int inside = 0;
    for (const Vec2& p : points) {
      const double a = (*l)->Clearance(p), b = unbounded.Clearance(p);
      ASSERT_EQ(std::signbit(a), std::signbit(b)) << name << " at " << p.transpose();
      ASSERT_EQ(a, b) << name << " at " << p.transpose();
      inside += a < 0.0;
      // ClearOf is Clearance >= c, for clearances that cut through the points' range.
      for (double c : {0.05, 0.35, 0.4, 1.0, std::max(1e-3, a), std::nextafter(std::max(1e-3, a), 10.0)}) {
        ASSERT_EQ((*l)->ClearOf(p, c), a >= c) << name << " at " << p.transpose() << " c " << c;
      }
    }
    EXPECT_GT(inside, 0) << name;  // some points fell inside obstacles
  }
}

TEST(ShippedLayouts, EveryLayoutLoadsUnderItsFileName) {
  const auto names = LayoutNames();
  for (const auto& name : kShipped) {
    EXPECT_NE(std::find(names.begin(), names.end(), name), names.end()) << name << " missing from " << LayoutDir();
  }
  for (const auto& name : names) {
    auto l = LoadNamed(name);
    ASSERT_TRUE(l.ok()) << l.status().message();
    EXPECT_EQ((*l)->name, name);
    EXPECT_FALSE((*l)->description.empty()) << name;
    EXPECT_FALSE((*l)->robot_routes.empty()) << name;
    EXPECT_GE((*l)->max_pedestrians, (*l)->default_pedestrians) << name;
  }
}

TEST(ShippedLayouts, TestFlagsAndPedestrianCountsFollowThePaper) {
  struct Expect { const char* name; bool test; int count; int max_at_least; };
  const Expect expected[] = {{"WALLS-A", false, 2, 2}, {"WALLS-B", false, 3, 3}, {"WALLS-F", false, 3, 3},
                             {"WALLS-G", true, 3, 3},  {"WALLS-H", true, 6, 6},  {"WALLS-I", true, 4, 16},
                             {"CIRCLE", false, 5, 10}};
  for (const auto& e : expected) {
    auto l = LoadNamed(e.name);
    ASSERT_TRUE(l.ok()) << l.status().message();
    EXPECT_EQ((*l)->test, e.test) << e.name;
    EXPECT_EQ((*l)->default_pedestrians, e.count) << e.name;
    EXPECT_GE((*l)->max_pedestrians, e.max_at_least) << e.name;
  }
  for (const auto& set : {"T1", "T2", "T3", "T4"}) {
    for (const auto& name : TrainingSet(set)) {
      auto l = LoadNamed(name);
      ASSERT_TRUE(l.ok()) << l.status().message();
      EXPECT_FALSE((*l)->test) << name << " is in training set " << set;
    }
  }
}

TEST(ShippedLayouts, AreasLeaveRoomForTheirAgents) {
  for (const auto& name : LayoutNames()) {
    auto l = LoadNamed(name);
    ASSERT_TRUE(l.ok()) << l.status().message();
    for (size_t i = 0; i < (*l)->robot_routes.size(); ++i) {
      EXPECT_GE(FreeFraction(**l, (*l)->robot_routes[i].start, 0.18), 0.9) << name << " robot.routes[" << i << "].start";
      EXPECT_GE(FreeFraction(**l, (*l)->robot_routes[i].goal, 0.18), 0.9) << name << " robot.routes[" << i << "].goal";
    }
    for (size_t i = 0; i < (*l)->pedestrian_starts.size(); ++i) {
      EXPECT_GE(FreeFraction(**l, (*l)->pedestrian_starts[i], 0.3), 0.9) << name << " pedestrians.starts[" << i << "]";
    }
    for (size_t i = 0; i < (*l)->pedestrian_ends.size(); ++i) {
      EXPECT_GE(FreeFraction(**l, (*l)->pedestrian_ends[i], 0.3), 0.9) << name << " pedestrians.ends[" << i << "]";
    }
  }
}

// A robot and a pedestrian placed anywhere in their areas at reset never overlap (0.18 m + 0.3 m).
TEST(ShippedLayouts, PedestrianStartsKeepClearOfRobotAreas) {
  for (const auto& name : LayoutNames()) {
    auto l = LoadNamed(name);
    ASSERT_TRUE(l.ok()) << l.status().message();
    for (size_t i = 0; i < (*l)->robot_routes.size(); ++i) {
      for (const Area* robot : {&(*l)->robot_routes[i].start, &(*l)->robot_routes[i].goal}) {
        for (size_t k = 0; k < (*l)->pedestrian_starts.size(); ++k) {
          const Area& ped = (*l)->pedestrian_starts[k];
          EXPECT_GE((robot->centre - ped.centre).norm() - robot->radius - ped.radius, 0.18 + 0.3)
              << name << " robot.routes[" << i << "] and pedestrians.starts[" << k << "]";
        }
      }
    }
  }
}

// Shortest 8-connected path (m) through cells with clearance >= `clearance`; infinity when there is none.
double GridPathLength(const Grid& g, const Vec2& from, const Vec2& to, double clearance) {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> dist(g.occupied.size(), inf);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  const int s = g.Index(g.CellX(from.x()), g.CellY(from.y())), t = g.Index(g.CellX(to.x()), g.CellY(to.y()));
  dist[s] = 0;
  open.push({0, s});
  while (!open.empty()) {
    auto [d, c] = open.top();
    open.pop();
    if (c == t) return d * g.resolution;
    if (d > dist[c]) continue;
    const int cx = c % g.width, cy = c / g.width;
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        if (!dx && !dy) continue;
        const int nx = cx + dx, ny = cy + dy;
        if (!g.InBounds(nx, ny) || g.clearance[g.Index(nx, ny)] < clearance) continue;
        const double nd = d + ((dx && dy) ? M_SQRT2 : 1.0);
        if (nd < dist[g.Index(nx, ny)]) dist[g.Index(nx, ny)] = nd, open.push({nd, g.Index(nx, ny)});
      }
    }
  }
  return inf;
}

// Routes are long enough to meet the layout's feature and short enough to drive in 500 steps of 0.25 s at 1 m/s.
TEST(ShippedLayouts, RobotRoutesAreDrivableInAnEpisode) {
  for (const auto& name : LayoutNames()) {
    auto l = LoadNamed(name);
    ASSERT_TRUE(l.ok()) << l.status().message();
    for (size_t i = 0; i < (*l)->robot_routes.size(); ++i) {
      const Route& r = (*l)->robot_routes[i];
      const double length = GridPathLength((*l)->grid, r.start.centre, r.goal.centre, 0.25);
      EXPECT_GE(length, 7.9) << name << " robot.routes[" << i << "]";
      EXPECT_LE(length, 30.0) << name << " robot.routes[" << i << "]";
    }
  }
}

TEST(ShippedLayouts, CircleCrossingPutsPedestriansOnTheCircleWithAntipodalEnds) {
  auto l = LoadNamed("CIRCLE");
  ASSERT_TRUE(l.ok()) << l.status().message();
  EXPECT_EQ((*l)->obstacles.size(), 4u);  // the world's border only
  ASSERT_EQ((*l)->pedestrian_starts.size(), (*l)->pedestrian_ends.size());
  const Vec2 centre(10, 10);
  for (size_t i = 0; i < (*l)->pedestrian_starts.size(); ++i) {
    const Vec2 s = (*l)->pedestrian_starts[i].centre, e = (*l)->pedestrian_ends[i].centre;
    EXPECT_NEAR((s - centre).norm(), 4.0, 1e-3) << i;
    EXPECT_NEAR((e - (2 * centre - s)).norm(), 0.0, 1e-3) << i;
  }
}

// ---- Loader errors: file, field path and reason ----

class LayoutFileErrors : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("socnav_layout_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    // A valid layout: a 2 m corridor along y = 5 in a 20 x 10 world.
    doc_ = Json::parse(R"({
      "name": "TMP", "world": [20, 10],
      "walls": [{"box": [0, 0, 20, 4]}, {"box": [0, 6, 20, 10]}],
      "robot": {"routes": [{"start": {"centre": [2, 5], "radius": 0.5}, "goal": {"centre": [18, 5], "radius": 0.5}}]},
      "pedestrians": {"count": 2, "max": 3,
                      "starts": [{"centre": [1, 5], "radius": 0.6}, {"centre": [10, 5], "radius": 0.6},
                                 {"centre": [19, 5], "radius": 0.6}],
                      "ends": [{"centre": [1, 5], "radius": 0.6}, {"centre": [19, 5], "radius": 0.6}]}
    })");
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  std::string Write(const std::string& text) {
    const std::string path = (dir_ / "layout.json").string();
    std::ofstream(path) << text;
    return path;
  }
  // The loader's error for doc_ written to a file; fails the test if it loads.
  std::string Error() { return ErrorOf(Write(doc_.dump(2))); }
  std::string ErrorOf(const std::string& path) {
    auto l = LoadLayoutFile(path);
    EXPECT_FALSE(l.ok()) << "loaded " << path;
    if (l.ok()) return "";
    const std::string message = l.status().message();
    EXPECT_NE(message.find(path), std::string::npos) << "no file name in: " << message;
    return message;
  }

  fs::path dir_;
  Json doc_;
};

#define EXPECT_MESSAGE_HAS(message, part) \
  EXPECT_NE((message).find(part), std::string::npos) << "'" << (part) << "' not in: " << (message)

TEST_F(LayoutFileErrors, TheValidBaseLoads) {
  auto l = LoadLayoutFile(Write(doc_.dump()));
  ASSERT_TRUE(l.ok()) << l.status().message();
}

TEST_F(LayoutFileErrors, MalformedJsonNamesTheFileAndPosition) {
  const std::string m = ErrorOf(Write(R"({"name": "TMP", "world": [20, 10],, })"));
  EXPECT_MESSAGE_HAS(m, "malformed JSON");
  EXPECT_MESSAGE_HAS(m, "line 1");
}

TEST_F(LayoutFileErrors, MissingFileSaysCannotOpen) {
  const std::string m = ErrorOf((dir_ / "absent.json").string());
  EXPECT_MESSAGE_HAS(m, "cannot open");
}

TEST_F(LayoutFileErrors, UnknownKeyAtTopLevel) {
  doc_["colour"] = "red";
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "colour: unknown key");
}

TEST_F(LayoutFileErrors, CircleCrossingMistakesNameTheField) {
  doc_["pedestrians"]["circle"] = Json::parse(R"({"centre": [10, 5], "radius": 6})");
  EXPECT_MESSAGE_HAS(Error(), "pedestrians.circle: the circle, its noise and a pedestrian's radius leave the world");
  doc_["pedestrians"]["circle"] = Json::parse(R"({"centre": [10, 5], "radius": 1, "spread": 2})");
  EXPECT_MESSAGE_HAS(Error(), "pedestrians.circle.spread: unknown key");
  doc_["pedestrians"]["circle"] = Json::parse(R"({"radius": 1})");
  EXPECT_MESSAGE_HAS(Error(), "pedestrians.circle.centre: required");
  doc_["pedestrians"]["circle"] = Json::parse(R"({"centre": [10, 5], "radius": 1, "noise": -1})");
  EXPECT_MESSAGE_HAS(Error(), "pedestrians.circle.noise");
  doc_["pedestrians"]["circle"] = Json::parse(R"({"centre": [10, 5], "radius": 1})");
  doc_["pedestrians"]["paired"] = true;
  doc_["pedestrians"]["ends"].push_back(doc_["pedestrians"]["ends"][0]);
  EXPECT_MESSAGE_HAS(Error(), "pedestrians.circle: not with pedestrians.paired");
  doc_["pedestrians"].erase("paired");
  auto l = LoadLayoutFile(Write(doc_.dump()));
  ASSERT_TRUE(l.ok()) << l.status().message();
  EXPECT_TRUE((*l)->pedestrian_circle.enabled);
  EXPECT_DOUBLE_EQ((*l)->pedestrian_circle.noise, 0.5);
}

TEST_F(LayoutFileErrors, UnknownKeyInANestedArea) {
  doc_["robot"]["routes"][0]["start"]["size"] = 1;
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "robot.routes[0].start.size: unknown key");
}

TEST_F(LayoutFileErrors, MissingWorld) {
  doc_.erase("world");
  EXPECT_MESSAGE_HAS(Error(), "world: required");
}

TEST_F(LayoutFileErrors, MissingRouteGoal) {
  doc_["robot"]["routes"][0].erase("goal");
  EXPECT_MESSAGE_HAS(Error(), "robot.routes[0].goal: required");
}

TEST_F(LayoutFileErrors, MissingAreaRadius) {
  doc_["pedestrians"]["ends"][1].erase("radius");
  EXPECT_MESSAGE_HAS(Error(), "pedestrians.ends[1].radius: required");
}

TEST_F(LayoutFileErrors, BoxWithX1BelowX0) {
  doc_["walls"][1]["box"] = {5, 6, 4, 10};
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "walls[1].box");
  EXPECT_MESSAGE_HAS(m, "x1 > x0");
}

TEST_F(LayoutFileErrors, SelfCrossingPolygon) {
  doc_["walls"].push_back({{"polygon", {{8, 6}, {14, 9}, {14, 6}, {8, 8}}}});  // a bow tie
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "walls[2].polygon");
  EXPECT_MESSAGE_HAS(m, "cross");
}

TEST_F(LayoutFileErrors, SymmetricBowTieIsNamedAsCrossing) {
  doc_["walls"].push_back({{"polygon", {{8, 6}, {12, 9}, {12, 6}, {8, 9}}}});  // zero signed area
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "walls[2].polygon");
  EXPECT_MESSAGE_HAS(m, "cross");
}

TEST_F(LayoutFileErrors, PedestrianStartSealedInAPocket) {
  // A wall across the corridor's east end seals starts[2] at (19, 5) in a pocket: no pedestrian spawned there
  // could ever leave (the end there moves out of the pocket, so only the start check can catch it).
  for (const Json& box : {Json{17.8, 3.8, 20, 4.0}, Json{17.8, 6.0, 20, 6.2}, Json{17.8, 4.0, 18.0, 6.0}}) {
    doc_["walls"].push_back({{"box", box}});
  }
  doc_["robot"]["routes"][0]["goal"]["centre"] = {16, 5};
  doc_["pedestrians"]["ends"][1]["centre"] = {15, 5};
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "pedestrians.starts[2]");
  EXPECT_MESSAGE_HAS(m, "no path wide enough");
}

TEST_F(LayoutFileErrors, PedestrianAreaCentreInsideAWall) {
  doc_["pedestrians"]["starts"][1]["centre"] = {10, 7};
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "pedestrians.starts[1]");
  EXPECT_MESSAGE_HAS(m, "inside a wall");
}

TEST_F(LayoutFileErrors, RouteGoalInsideAWall) {
  doc_["robot"]["routes"][0]["goal"]["centre"] = {18, 2};
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "robot.routes[0].goal");
  EXPECT_MESSAGE_HAS(m, "inside a wall");
}

TEST_F(LayoutFileErrors, WallsLeavingNoPathFromStartToGoal) {
  doc_["walls"].push_back({{"box", {12, 4, 13, 6}}});  // closes the corridor
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "robot.routes[0]");
  EXPECT_MESSAGE_HAS(m, "no path");
}

TEST_F(LayoutFileErrors, PedestrianEndBehindAGapTooNarrowForAPedestrian) {
  doc_["robot"]["routes"][0]["goal"]["centre"] = {10, 5};
  doc_["walls"].push_back({{"box", {12, 4.5, 13, 6}}});  // leaves 0.5 m: the robot passes, a pedestrian does not
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "pedestrians.ends[1]");
  EXPECT_MESSAGE_HAS(m, "no path wide enough");
}

TEST_F(LayoutFileErrors, PedestrianMaxThatDoesNotFit) {
  doc_["pedestrians"]["max"] = 12;
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "pedestrians.max");
  EXPECT_MESSAGE_HAS(m, "do not fit");
}

TEST_F(LayoutFileErrors, PedestrianMaxBelowCount) {
  doc_["pedestrians"]["max"] = 1;
  EXPECT_MESSAGE_HAS(Error(), "pedestrians.max");
}

TEST_F(LayoutFileErrors, NonNumberBoxCoordinate) {
  doc_["walls"][0]["box"] = {0, 0, "20", 4};
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "walls[0].box");
  EXPECT_MESSAGE_HAS(m, "expected [x0, y0, x1, y1]");
}

TEST_F(LayoutFileErrors, NonNumberAreaCentre) {
  doc_["robot"]["routes"][0]["start"]["centre"] = {"2", 5};
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "robot.routes[0].start.centre");
  EXPECT_MESSAGE_HAS(m, "two numbers");
}

TEST_F(LayoutFileErrors, NonNumberPolygonPoint) {
  doc_["walls"].push_back({{"polygon", {{8, 6}, {12, 6}, {12, nullptr}}}});
  EXPECT_MESSAGE_HAS(Error(), "walls[2].polygon[2]");
}

TEST_F(LayoutFileErrors, NonNumberRadius) {
  doc_["pedestrians"]["starts"][0]["radius"] = "big";
  const std::string m = Error();
  EXPECT_MESSAGE_HAS(m, "pedestrians.starts[0].radius");
  EXPECT_MESSAGE_HAS(m, "expected a number");
}

TEST_F(LayoutFileErrors, NonIntegerCount) {
  doc_["pedestrians"]["count"] = 2.5;
  EXPECT_MESSAGE_HAS(Error(), "pedestrians.count: expected an integer");
}

// ---- SVG ----

size_t Count(const std::string& text, const std::string& part) {
  size_t n = 0;
  for (size_t at = text.find(part); at != std::string::npos; at = text.find(part, at + 1)) ++n;
  return n;
}

TEST(LayoutSvg, DrawsWallsAreasArrowsAndName) {
  auto l = LoadNamed("WALLS-B");
  ASSERT_TRUE(l.ok()) << l.status().message();
  const std::string svg = RenderLayoutSvg(**l);
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  EXPECT_NE(svg.find(">WALLS-B<"), std::string::npos);
  EXPECT_EQ(Count(svg, "<polygon"), (*l)->obstacles.size());  // border boxes included, clipped to the world
  EXPECT_NE(svg.find("clip-path=\"url(#world)\""), std::string::npos);
  EXPECT_EQ(Count(svg, "marker-end=\"url(#arrow)\""), (*l)->robot_routes.size());
  const size_t areas = 2 * (*l)->robot_routes.size() + (*l)->pedestrian_starts.size() + (*l)->pedestrian_ends.size();
  EXPECT_EQ(Count(svg, "<circle"), areas + 4);  // + 4 legend swatches
  EXPECT_NE(svg.find("5 m"), std::string::npos);  // the scale bar
}

TEST(LayoutSvg, DrawsAnEpisodeOverlay) {
  auto l = LoadNamed("WALLS-A");
  ASSERT_TRUE(l.ok()) << l.status().message();
  SvgOverlay o;
  o.robot_trajectory = {{3, 10}, {5, 10.2}, {7, 10}};
  o.planned_path = {{3, 10}, {4, 10}, {5, 10}};
  o.pedestrian_trajectories = {{{18, 10}, {12, 10.5}}, {{1, 10}, {2, 9.8}}};
  o.robot_final = Vec2(7, 10);
  o.pedestrians_final = {{12, 10.5}, {2, 9.8}};
  o.episode_goal = Vec2(17, 10);
  o.caption = "collision <pedestrian> at step 40";
  const std::string plain = RenderLayoutSvg(**l);
  const std::string svg = RenderLayoutSvg(**l, &o);
  EXPECT_EQ(Count(svg, "<polyline"), 4u);  // robot, planned path, 2 pedestrians
  EXPECT_EQ(Count(svg, "marker-end=\"url(#arrow)\""), 0u);  // route arrows give way to the episode
  EXPECT_EQ(Count(svg, "<circle") - Count(plain, "<circle"), 3u + 2u + 1u + 2u);  // path, peds, robot, goal
  EXPECT_NE(svg.find("collision &lt;pedestrian&gt; at step 40"), std::string::npos);
}

}  // namespace
}  // namespace socnav::layout
