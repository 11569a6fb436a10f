#include "core/layout/procedural.h"

#include <gtest/gtest.h>

#include <cmath>
#include <queue>
#include <set>

#include "core/layout/free_fraction_test_util.h"

namespace socnav::layout {
namespace {

using Json = nlohmann::json;

// Path length (m, 4-connected cells at `clearance`) from a to b; -1 when unreached.
double PathLength(const Grid& g, const Vec2& a, const Vec2& b, double clearance) {
  std::vector<int> dist(g.occupied.size(), -1);
  const int s = g.Index(g.CellX(a.x()), g.CellY(a.y())), t = g.Index(g.CellX(b.x()), g.CellY(b.y()));
  std::queue<int> open;
  open.push(s);
  dist[s] = 0;
  while (!open.empty()) {
    const int c = open.front();
    open.pop();
    if (c == t) return dist[c] * g.resolution;
    const int cx = c % g.width, cy = c / g.width;
    const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
    for (int k = 0; k < 4; ++k) {
      if (!g.InBounds(cx + dx[k], cy + dy[k])) continue;
      const int n = g.Index(cx + dx[k], cy + dy[k]);
      if (dist[n] >= 0 || g.clearance[n] < clearance) continue;
      dist[n] = dist[c] + 1;
      open.push(n);
    }
  }
  return -1;
}

TEST(Procedural, SameSeedSameLayoutOtherSeedOther) {
  const ProcParams p;
  auto a = GenerateLayout(42, p, "PROC-42", false);
  auto b = GenerateLayout(42, p, "PROC-42", false);
  auto c = GenerateLayout(43, p, "PROC-43", false);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok()) << a.status().message() << b.status().message() << c.status().message();
  EXPECT_EQ(a->doc.dump(), b->doc.dump());
  EXPECT_EQ(a->features.ToJson(), b->features.ToJson());
  Json cw = c->doc, aw = a->doc;
  cw.erase("name"), aw.erase("name");
  EXPECT_NE(aw.dump(), cw.dump());
  // The loader's cache returns the generated layout under its name.
  auto named = LoadNamed("PROC-42");
  ASSERT_TRUE(named.ok()) << named.status().message();
  EXPECT_EQ((*named)->obstacles.size(), a->layout->obstacles.size());
  EXPECT_EQ((*named)->name, "PROC-42");
  EXPECT_FALSE((*named)->test);
}

// Every generated layout of a seed range passes the checks the generator promises, beyond the loader's.
TEST(Procedural, LayoutsKeepTheirPromises) {
  const ProcParams p;
  std::set<std::string> kinds;
  int doors = 0;
  for (uint64_t seed = 100; seed < 125; ++seed) {
    auto g = GenerateLayout(seed, p, ProcName(seed), false);
    ASSERT_TRUE(g.ok()) << g.status().message();
    const Layout& l = *g->layout;
    const std::string name = l.name;
    kinds.insert(g->features.kind);
    EXPECT_EQ(l.world_max, Vec2(20, 20)) << name;
    EXPECT_EQ(l.max_pedestrians, kProcMaxPedestrians) << name;
    EXPECT_EQ(l.default_pedestrians, p.pedestrians) << name;
    // Few obstacles: the solid is merged boxes, not cells.
    EXPECT_LT(l.obstacles.size(), 60u) << name;
    for (double w : g->features.corridor_widths) {
      EXPECT_GE(w, p.corridor_width_min - 1e-9) << name;
      EXPECT_LE(w, p.corridor_width_max + 1e-9) << name;
    }
    for (double d : g->features.door_widths) {
      ++doors;
      EXPECT_GE(d, p.door_width_min - 1e-9) << name;
      EXPECT_LE(d, p.door_width_max + 1e-9) << name;
    }
    ASSERT_FALSE(l.robot_routes.empty()) << name;
    for (const Route& r : l.robot_routes) {
      EXPECT_GE(FreeFraction(l, r.start, 0.18), 0.9) << name;
      EXPECT_GE(FreeFraction(l, r.goal, 0.18), 0.9) << name;
      // Path length within range (4-connected paths are at most sqrt(2) longer than the generator's 8-connected).
      const double len = PathLength(l.grid, r.start.centre, r.goal.centre, 0.25);
      EXPECT_GE(len, p.route_length_min - 0.1) << name;
      EXPECT_LE(len, 1.42 * p.route_length_max) << name;
      // The robot's areas are in the pedestrians' world.
      EXPECT_GE(PathLength(l.grid, r.start.centre, l.pedestrian_starts[0].centre, 0.18), 0.0) << name;
    }
    double capacity = 0;
    for (const Area& a : l.pedestrian_starts) {
      EXPECT_GE(FreeFraction(l, a, 0.3), 0.9) << name;
      capacity += std::max(1.0, a.radius * a.radius / (0.65 * 0.65));
      for (const Route& r : l.robot_routes) {
        for (const Area& ra : {r.start, r.goal}) {
          EXPECT_GE((a.centre - ra.centre).norm() - a.radius - ra.radius, 0.48 - 1e-6) << name;
        }
      }
    }
    EXPECT_GE(capacity, kProcMaxPedestrians) << name;
    for (const Area& a : l.pedestrian_ends) EXPECT_GE(FreeFraction(l, a, 0.3), 0.9) << name;
  }
  EXPECT_EQ(kinds.size(), 5u) << "every skeleton appears in 25 seeds";
  EXPECT_GT(doors, 10);
}

TEST(Procedural, ParamsAreValidatedWithClearErrors) {
  auto ok = ProcParams::FromJson(Json::parse(R"({"corridor_width_min": 1.5, "kinds": ["U", "hall"]})"));
  ASSERT_TRUE(ok.ok()) << ok.status().message();
  EXPECT_EQ(ok->corridor_width_min, 1.5);
  EXPECT_EQ(ok->kinds, (std::vector<std::string>{"U", "hall"}));
  EXPECT_EQ(ok->door_width_max, 1.4);  // default kept

  auto unknown = ProcParams::FromJson(Json::parse(R"({"corridor_widht_min": 1.5})"));
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("corridor_widht_min"), std::string::npos) << unknown.status().message();

  auto narrow = ProcParams::FromJson(Json::parse(R"({"door_width_min": 0.5})"));
  ASSERT_FALSE(narrow.ok());
  EXPECT_NE(narrow.status().message().find("door_width_min: 0.5 m is outside [0.65, 2] m"), std::string::npos)
      << narrow.status().message();

  auto inverted = ProcParams::FromJson(Json::parse(R"({"corridor_width_min": 2.5, "corridor_width_max": 2.0})"));
  ASSERT_FALSE(inverted.ok());
  EXPECT_NE(inverted.status().message().find("corridor_width_max"), std::string::npos) << inverted.status().message();

  auto kind = ProcParams::FromJson(Json::parse(R"({"kinds": ["L", "Z"]})"));
  ASSERT_FALSE(kind.ok());
  EXPECT_NE(kind.status().message().find("kinds[1]: unknown skeleton \"Z\""), std::string::npos)
      << kind.status().message();

  auto not_int = ProcParams::FromJson(Json::parse(R"({"routes": 1.5})"));
  EXPECT_FALSE(not_int.ok());

  ProcParams bad;
  bad.max_pedestrians = 1;  // below pedestrians (3)
  auto g = GenerateLayout(1, bad, "X", false);
  ASSERT_FALSE(g.ok());
  EXPECT_NE(g.status().message().find("max_pedestrians"), std::string::npos) << g.status().message();
}

TEST(Procedural, ParametersShapeTheLayouts) {
  ProcParams p;
  p.kinds = {"hall"};
  p.pillars_min = p.pillars_max = 3;
  p.door_width_min = p.door_width_max = 0.8;
  for (uint64_t seed = 7; seed < 10; ++seed) {
    auto g = GenerateLayout(seed, p, "H", false);
    ASSERT_TRUE(g.ok()) << g.status().message();
    EXPECT_EQ(g->features.kind, "hall");
    EXPECT_LE(g->features.pillars, 3);
    for (double d : g->features.door_widths) EXPECT_NEAR(d, 0.8, 1e-9);
  }
}

TEST(Procedural, NamesSetsAndFamilies) {
  uint64_t seed = 0;
  EXPECT_TRUE(ParseProcName("PROC-0", &seed));
  EXPECT_EQ(seed, 0u);
  EXPECT_TRUE(ParseProcName("PROC-1000199", &seed));
  EXPECT_EQ(seed, 1000199u);
  for (const char* bad : {"PROC-", "PROC-01", "PROC--1", "PROC-1a", "PROC-99999999999", "PROC-2147483648", "proc-1"}) {
    EXPECT_FALSE(ParseProcName(bad, &seed)) << bad;
  }
  auto bad = LoadNamed("PROC-01");
  EXPECT_FALSE(bad.ok());

  const auto proc = TrainingSet("PROC");
  ASSERT_EQ(proc.size(), kProcTrainCount);
  EXPECT_EQ(proc.front(), "PROC-1");
  const auto mixed = TrainingSet("T1+PROC");
  ASSERT_EQ(mixed.size(), kProcTrainCount + 3);
  EXPECT_EQ(mixed[0], "WALLS-A");
  EXPECT_EQ(mixed[3], "PROC-1");

  const auto family = ProcFamily("PROC-TEST-3");
  EXPECT_EQ(family, (std::vector<std::string>{"PROC-1000000", "PROC-1000001", "PROC-1000002"}));
  EXPECT_EQ(ProcFamily("PROC-VAL-1"), (std::vector<std::string>{"PROC-500000"}));
  for (const char* no : {"PROC-TEST-0", "PROC-TEST-1001", "PROC-TEST-", "PROC-TEST-x", "WALLS-A"}) {
    EXPECT_TRUE(ProcFamily(no).empty()) << no;
  }
  // Training, validation and test ranges are disjoint, and test layouts say so.
  EXPECT_LT(kProcTrainFirst + kProcTrainCount, kProcValidationFirst);
  EXPECT_LT(kProcValidationFirst + 1000, kProcTestFirst);
  auto test_layout = LoadNamed("PROC-1000000");
  ASSERT_TRUE(test_layout.ok()) << test_layout.status().message();
  EXPECT_TRUE((*test_layout)->test);
}

}  // namespace
}  // namespace socnav::layout
