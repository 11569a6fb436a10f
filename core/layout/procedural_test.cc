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

// A robot route's areas are free for the robot and its path length is within the parameters' range
// (4-connected paths are at most sqrt(2) longer than the generator's 8-connected ones).
void ExpectRouteInRange(const Layout& l, const Route& r, const ProcParams& p) {
  EXPECT_GE(FreeFraction(l, r.start, 0.18), 0.9) << l.name;
  EXPECT_GE(FreeFraction(l, r.goal, 0.18), 0.9) << l.name;
  const double len = PathLength(l.grid, r.start.centre, r.goal.centre, 0.25);
  EXPECT_GE(len, p.route_length_min - 0.1) << l.name;
  EXPECT_LE(len, 1.42 * p.route_length_max) << l.name;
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
      ExpectRouteInRange(l, r, p);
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

// What both apartment families promise of a layout `g` of params `p`: a 16 m world, doors of 0.7-1 m, routes
// in range (counted into *routes, and into *through_doors those that a door of at most 1 m is on: no path at
// 0.55 m clearance), pedestrian start areas that are free and hold max_pedestrians.
void ExpectApartmentPromises(const ProcLayout& g, const ProcParams& p, int* routes, int* through_doors) {
  const Layout& l = *g.layout;
  const std::string name = l.name;
  EXPECT_EQ(l.world_max, Vec2(16, 16)) << name;
  EXPECT_EQ(l.max_pedestrians, kProcMaxPedestrians) << name;
  for (double d : g.features.door_widths) {
    EXPECT_GE(d, 0.7 - 1e-9) << name;
    EXPECT_LE(d, 1.0 + 1e-9) << name;
  }
  EXPECT_FALSE(l.robot_routes.empty()) << name;
  for (const Route& r : l.robot_routes) {
    ExpectRouteInRange(l, r, p);
    ++*routes;
    if (PathLength(l.grid, r.start.centre, r.goal.centre, 0.55) < 0) ++*through_doors;
  }
  double capacity = 0;
  for (const Area& a : l.pedestrian_starts) {
    EXPECT_GE(FreeFraction(l, a, 0.3), 0.9) << name;
    capacity += std::max(1.0, a.radius * a.radius / (0.65 * 0.65));
  }
  EXPECT_GE(capacity, kProcMaxPedestrians) << name;
}

// The apartment family: rooms along a hall behind doors of 0.7-1 m, robot routes from room to room that
// need those doors (the living room's opening may be as wide as the hall), and every promise of the other
// skeletons.
TEST(Procedural, FlatsAreApartmentsWhoseRoutesPassNarrowDoors) {
  const ProcParams p = FlatParams();
  int routes = 0, through_doors = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    auto g = GenerateLayout(seed, p, FlatName(seed), false);
    ASSERT_TRUE(g.ok()) << g.status().message();
    EXPECT_EQ(g->features.kind, "flat") << g->layout->name;
    EXPECT_GE(g->features.rooms, 2) << g->layout->name;
    EXPECT_GE(g->features.door_widths.size(), 2u) << g->layout->name;
    ExpectApartmentPromises(*g, p, &routes, &through_doors);
  }
  EXPECT_GE(through_doors, routes * 3 / 4) << through_doors << " of " << routes << " routes pass a door";
  // The other families are untouched by the flat's parameters: the defaults draw no flats.
  for (uint64_t seed = 100; seed < 110; ++seed) {
    auto g = GenerateNamed(ProcName(seed));
    ASSERT_TRUE(g.ok()) << g.status().message();
    EXPECT_NE(g->features.kind, "flat");
  }
}

// The apartments of rooms: no hall, 3-8 rooms that open into each other through doors of 0.7-1 m (and some
// walls that stop short), robot routes from room to room, and every promise of the other skeletons.
TEST(Procedural, RoomsAreApartmentsWithoutAHallWhoseRoutesPassDoors) {
  const ProcParams p = RoomsParams();
  int routes = 0, through_doors = 0, doors = 0, rooms = 0;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    auto g = GenerateLayout(seed, p, RoomsName(seed), false);
    ASSERT_TRUE(g.ok()) << g.status().message();
    const std::string name = g->layout->name;
    EXPECT_EQ(g->features.kind, "rooms") << name;
    EXPECT_TRUE(g->features.corridor_widths.empty()) << name << ": no hall, no corridor";
    EXPECT_GE(g->features.rooms, 3) << name;
    EXPECT_LE(g->features.rooms, p.max_rooms) << name;
    rooms += g->features.rooms;
    doors += static_cast<int>(g->features.door_widths.size());
    ExpectApartmentPromises(*g, p, &routes, &through_doors);
  }
  // Rooms open into each other: a spanning tree's worth of openings at least, most of them doors, and most
  // routes need a door (no path at 0.55 m clearance).
  EXPECT_GE(doors, (rooms - 20) * 3 / 4) << doors << " doors in " << rooms << " rooms";
  EXPECT_GE(through_doors, routes * 3 / 4) << through_doors << " of " << routes << " routes pass a door";
  std::printf("ROOMS-1..20: %d rooms, %d doors, %d of %d routes pass a door\n", rooms, doors, through_doors, routes);
  // The other families are untouched: flats stay flats.
  auto flat = GenerateNamed(FlatName(3));
  ASSERT_TRUE(flat.ok());
  EXPECT_EQ(flat->features.kind, "flat");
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
  EXPECT_NE(kind.status().message().find("kinds[1]: unknown skeleton \"Z\" (L, T, X, U, hall, flat, rooms)"), std::string::npos)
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

  // The apartments: FLAT-<seed> on the same seed ranges, their sets and families.
  std::string prefix;
  EXPECT_TRUE(ParseGeneratedName("FLAT-7", &prefix, &seed));
  EXPECT_EQ(prefix, "FLAT");
  EXPECT_EQ(seed, 7u);
  EXPECT_TRUE(ParseGeneratedName("PROC-7", &prefix, &seed));
  EXPECT_EQ(prefix, "PROC");
  for (const char* no : {"FLAT-", "FLAT-07", "flat-7", "FLAT-7x"}) EXPECT_FALSE(ParseProcName(no, &seed)) << no;
  auto flat = LoadNamed("FLAT-7");
  ASSERT_TRUE(flat.ok()) << flat.status().message();
  auto direct = GenerateLayout(7, FlatParams(), "FLAT-7", false);
  ASSERT_TRUE(direct.ok()) << direct.status().message();
  EXPECT_EQ((*flat)->obstacles.size(), direct->layout->obstacles.size());
  EXPECT_EQ((*flat)->world_max, Vec2(16, 16));
  const auto flats = TrainingSet("FLAT");
  ASSERT_EQ(flats.size(), kProcTrainCount);
  EXPECT_EQ(flats.front(), "FLAT-1");
  const auto all = TrainingSet("T1+PROC+FLAT");
  ASSERT_EQ(all.size(), 2 * kProcTrainCount + 3);
  EXPECT_EQ(all[3], "PROC-1");
  EXPECT_EQ(all[3 + kProcTrainCount], "FLAT-1");
  EXPECT_EQ(ProcFamily("FLAT-VAL-2"), (std::vector<std::string>{"FLAT-500000", "FLAT-500001"}));
  EXPECT_EQ(ProcFamily("FLAT-TEST-1"), (std::vector<std::string>{"FLAT-1000000"}));
  EXPECT_TRUE(ProcFamily("FLAT-TEST-0").empty());
  auto flat_test = LoadNamed("FLAT-1000000");
  ASSERT_TRUE(flat_test.ok()) << flat_test.status().message();
  EXPECT_TRUE((*flat_test)->test);

  // The apartments of rooms: ROOMS-<seed>, the same ranges, their sets and families.
  EXPECT_TRUE(ParseGeneratedName("ROOMS-12", &prefix, &seed));
  EXPECT_EQ(prefix, "ROOMS");
  EXPECT_EQ(seed, 12u);
  for (const char* no : {"ROOMS-", "ROOMS-012", "rooms-1", "ROOM-1", "ROOMSX-1", "ROOMS-1.5"}) {
    EXPECT_FALSE(ParseProcName(no, &seed)) << no;
  }
  auto rooms = LoadNamed("ROOMS-12");
  ASSERT_TRUE(rooms.ok()) << rooms.status().message();
  auto rooms_direct = GenerateLayout(12, RoomsParams(), "ROOMS-12", false);
  ASSERT_TRUE(rooms_direct.ok()) << rooms_direct.status().message();
  EXPECT_EQ((*rooms)->obstacles.size(), rooms_direct->layout->obstacles.size());
  EXPECT_EQ(TrainingSet("ROOMS").front(), "ROOMS-1");
  EXPECT_EQ(TrainingSet("ROOMS").size(), kProcTrainCount);
  const auto four = TrainingSet("T1+PROC+FLAT+ROOMS");
  ASSERT_EQ(four.size(), 3 * kProcTrainCount + 3);
  EXPECT_EQ(four[3 + 2 * kProcTrainCount], "ROOMS-1");
  EXPECT_EQ(ProcFamily("ROOMS-VAL-2"), (std::vector<std::string>{"ROOMS-500000", "ROOMS-500001"}));
  EXPECT_EQ(ProcFamily("ROOMS-TEST-1"), (std::vector<std::string>{"ROOMS-1000000"}));
  EXPECT_TRUE(ProcFamily("ROOMS-TEST-0").empty());
  auto rooms_test = LoadNamed("ROOMS-1000000");
  ASSERT_TRUE(rooms_test.ok()) << rooms_test.status().message();
  EXPECT_TRUE((*rooms_test)->test);
  auto unknown = GenerateNamed("ROOM-3");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("not PROC-<seed>, FLAT-<seed> or ROOMS-<seed>"), std::string::npos)
      << unknown.status().message();
}

}  // namespace
}  // namespace socnav::layout
