#include "core/plan/planner.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace socnav::plan {
namespace {

// A 10 x 10 room with a wall across it and a 2 m gap on the right.
std::shared_ptr<const layout::Layout> RoomWithGap() {
  auto doc = nlohmann::json::parse(R"({
    "name": "gap", "world": [10, 10],
    "walls": [{"box": [0, 4.5, 8, 5.5]}],
    "robot": {"routes": [{"start": {"centre": [2, 2], "radius": 0.2}, "goal": {"centre": [2, 8], "radius": 0.2}}]}
  })");
  auto l = layout::ParseLayout(doc, "gap.json");
  EXPECT_TRUE(l.ok()) << l.status().message();
  return *l;
}

void ExpectClearPath(const layout::Layout& l, const PlanResult& r, const Vec2& s, const Vec2& g, double c) {
  ASSERT_TRUE(r.ok()) << PlanErrorName(r.error);
  EXPECT_EQ(r.path.front(), s);
  EXPECT_EQ(r.path.back(), g);
  for (size_t i = 1; i < r.path.size(); ++i) EXPECT_TRUE(SegmentClear(l.grid, r.path[i - 1], r.path[i], c));
}

TEST(Planner, BothPlannersGoThroughTheGap) {
  auto l = RoomWithGap();
  for (const char* name : {"ompl", "grid"}) {
    auto p = MakePlanner(name, l, 0.25);
    auto r = p->Plan({2, 2}, {2, 8}, 7);
    ExpectClearPath(*l, r, {2, 2}, {2, 8}, 0.25);
    // The only way round is through the gap at x in [8, 10].
    double max_x = 0;
    for (auto& q : r.path) max_x = std::max(max_x, q.x());
    EXPECT_GT(max_x, 8.0) << name;
    // Shortcutting leaves a near-shortest path (straight-line legs around the wall's end: ~ 2 * 6.5 m).
    EXPECT_LT(geom::PolylineLength(r.path), 15.0) << name;
  }
}

TEST(Planner, NamesEachFailure) {
  auto l = RoomWithGap();
  for (const char* name : {"ompl", "grid"}) {
    auto p = MakePlanner(name, l, 0.25);
    EXPECT_EQ(p->Plan({4, 5}, {2, 8}, 1).error, PlanError::kStartOccupied) << name;
    EXPECT_EQ(p->Plan({2, 2}, {4, 5}, 1).error, PlanError::kGoalOccupied) << name;
  }
  // A clearance that the 2 m gap cannot give (radius 1.2 m): no path.
  auto grid = MakeGridPlanner(l, 1.2);
  EXPECT_EQ(grid->Plan({2, 2}, {2, 8.6}, 1).error, PlanError::kNoPath);
  // RRT-Connect is not run between the two sides: they are apart on the clearance grid (the reference set-up
  // spends its budget and times out).
  auto ompl = MakeOmplPlanner(l, 1.2);
  EXPECT_EQ(ompl->Plan({2, 2}, {2, 8.6}, 1).error, PlanError::kNoPath);
  auto ref = MakeOmplPlanner(l, 1.2, 20000, RrtPath::kReference);
  EXPECT_EQ(ref->Plan({2, 2}, {2, 8.6}, 1).error, PlanError::kTimeout);
}

TEST(Planner, OmplIsDeterministicPerSeed) {
  auto l = RoomWithGap();
  auto a = MakeOmplPlanner(l, 0.25), b = MakeOmplPlanner(l, 0.25);
  (void)b->Plan({1, 1}, {9, 9}, 99);  // a different history must not matter
  auto ra = a->Plan({2, 2}, {2, 8}, 5), rb = b->Plan({2, 2}, {2, 8}, 5);
  ASSERT_TRUE(ra.ok() && rb.ok());
  EXPECT_EQ(ra.path, rb.path);
}

// The two RRT-Connect implementations (socnav's own, OMPL's stock set-up) give the same paths and errors for
// the same seeds: on every shipped layout and a generated corridor world and apartment, at the env's two clearances, with the budget the env gives and
// with budgets small enough that many plans end at the budget (the last iteration counts the same).
TEST(Planner, RrtConnectImplementationsGiveTheReferencePaths) {
  std::vector<std::string> names = layout::LayoutNames();
  names.push_back("PROC-1");
  names.push_back("FLAT-1");
  int planned = 0, timed_out = 0;
  for (const std::string& name : names) {
    auto l = layout::LoadNamed(name);
    ASSERT_TRUE(l.ok()) << l.status().message();
    for (double clearance : {0.48, 0.23}) {
      if (!std::any_of((*l)->grid.clearance.begin(), (*l)->grid.clearance.end(),
                       [&](float c) { return c >= clearance; })) {
        continue;
      }
      for (int budget : {3000, 7, 40}) {
        auto ref = MakeOmplPlanner(*l, clearance, budget, RrtPath::kReference);
        auto own = MakeOmplPlanner(*l, clearance, budget, RrtPath::kOwn);
        Rng rng(11 + budget);
        const int trials = budget == 3000 ? 40 : 15;
        for (int trial = 0; trial < trials; ++trial) {
          auto free_point = [&] {
            Vec2 p;
            do {
              p = Vec2(rng.Uniform((*l)->world_min.x(), (*l)->world_max.x()),
                       rng.Uniform((*l)->world_min.y(), (*l)->world_max.y()));
            } while ((*l)->grid.ClearanceAt(p) < clearance);
            return p;
          };
          const Vec2 a = free_point(), b = free_point();
          const uint64_t seed = rng.Next();
          const PlanResult r = ref->Plan(a, b, seed), o = own->Plan(a, b, seed);
          const std::string where = name + " clearance " + std::to_string(clearance) + " budget " +
                                    std::to_string(budget) + " trial " + std::to_string(trial);
          // Where the two points are apart on the grid the stock set-up times out and the own planner says
          // no_path at once; every other outcome is the same.
          if (!(r.error == PlanError::kTimeout && o.error == PlanError::kNoPath)) {
            ASSERT_EQ(r.error, o.error) << where;
          }
          ASSERT_EQ(r.path, o.path) << where;
          planned += r.ok();
          timed_out += o.error == PlanError::kTimeout;
        }
      }
    }
  }
  EXPECT_GT(planned, 1000);
  EXPECT_GT(timed_out, 200);
}

// SegmentClear passes runs of samples the clearance proves clear: the verdicts are the reference's, on every
// shipped layout, for segments of every length, some of them leaving the grid.
TEST(Planner, SegmentClearGivesTheReferenceVerdicts) {
  int clear = 0, blocked = 0;
  for (const std::string& name : layout::LayoutNames()) {
    auto l = layout::LoadNamed(name);
    ASSERT_TRUE(l.ok()) << l.status().message();
    const layout::Grid& g = (*l)->grid;
    Rng rng(5);
    const Vec2 lo = (*l)->world_min - Vec2(1, 1), hi = (*l)->world_max + Vec2(1, 1);
    for (int trial = 0; trial < 3000; ++trial) {
      const Vec2 a(rng.Uniform(lo.x(), hi.x()), rng.Uniform(lo.y(), hi.y()));
      const double len = rng.Uniform(0.0, trial % 3 == 0 ? 1.0 : 12.0);
      const double angle = rng.Uniform(-M_PI, M_PI);
      const Vec2 b = a + len * Vec2(std::cos(angle), std::sin(angle));
      for (double c : {0.05, 0.23, 0.48}) {
        const bool want = SegmentClearReference(g, a, b, c);
        ASSERT_EQ(SegmentClear(g, a, b, c), want) << name << " trial " << trial << " clearance " << c;
        ASSERT_EQ(SegmentClear(g, b, a, c), want) << name << " trial " << trial << " reversed";
        (want ? clear : blocked)++;
      }
    }
  }
  EXPECT_GT(clear, 1000);
  EXPECT_GT(blocked, 1000);
}

TEST(Planner, DistanceFieldIsGeodesic) {
  auto l = RoomWithGap();
  const auto& g = l->grid;
  auto field = DistanceField(g, CellsInDisc(g, {2, 8}, 0.2), 0.3);
  const float d = field[g.Index(g.CellX(2), g.CellY(2))];
  // Around the wall: at least the straight-line legs via the gap, at most 1.1x of them.
  const double legs = (Vec2(2, 2) - Vec2(8.3, 4.2)).norm() + (Vec2(8.3, 5.8) - Vec2(2, 8)).norm() + 1.6;
  EXPECT_GT(d, legs * 0.9);
  EXPECT_LT(d, legs * 1.15);
}

// A 0.7 m door (x 4.65-5.35) in a 1 m wall across a 10 x 10 room: the robot's preferred clearance (0.48 m)
// does not pass it, the tight one (0.23 m) does, and the tight path then hugs the jambs on its way there.
TEST(Planner, WidenPathKeepsOffCornersAndCentresTheDoor) {
  auto doc = nlohmann::json::parse(R"({
    "name": "door", "world": [10, 10],
    "walls": [{"box": [0, 4.5, 4.65, 5.5]}, {"box": [5.35, 4.5, 10, 5.5]}],
    "robot": {"routes": [{"start": {"centre": [2, 2], "radius": 0.2}, "goal": {"centre": [8, 8], "radius": 0.2}}]}
  })");
  auto parsed = layout::ParseLayout(doc, "door.json");
  ASSERT_TRUE(parsed.ok()) << parsed.status().message();
  std::shared_ptr<const layout::Layout> l = *parsed;
  const double tight = 0.23, preferred = 0.48;
  EXPECT_EQ(MakeOmplPlanner(l, preferred)->Plan({2, 2}, {8, 8}, 3).error, PlanError::kNoPath);
  const PlanResult r = MakeOmplPlanner(l, tight)->Plan({2, 2}, {8, 8}, 3);
  ASSERT_TRUE(r.ok());
  const std::vector<Vec2> wide = WidenPath(l->grid, r.path, tight, preferred);
  EXPECT_EQ(wide, WidenPath(l->grid, r.path, tight, preferred));  // a function of its inputs
  EXPECT_EQ(wide.front(), r.path.front());
  EXPECT_EQ(wide.back(), r.path.back());
  for (size_t i = 1; i < wide.size(); ++i) EXPECT_TRUE(SegmentClear(l->grid, wide[i - 1], wide[i], tight)) << i;
  // Outside the wall's band the tight path passes a jamb closer than the door's middle is to it; the widened
  // one does not (the grid's clearance at the door's middle: 0.325 m).
  auto min_clearance_outside = [&](const std::vector<Vec2>& path) {
    double m = 1e9;
    for (const Vec2& p : geom::ResamplePolyline(path, 0.05)) {
      if (std::abs(p.y() - 5.0) > 0.5) m = std::min(m, l->grid.ClearanceAt(p));
    }
    return m;
  };
  const double middle = l->grid.ClearanceAt({5.0, 5.0});
  EXPECT_LT(min_clearance_outside(r.path), middle - 0.05);
  EXPECT_GE(min_clearance_outside(wide), middle);
  // In the door the points sit on its middle line, and the path is barely longer.
  for (const Vec2& p : wide) {
    if (std::abs(p.y() - 5.0) <= 0.5) {
      EXPECT_NEAR(p.x(), 5.0, 0.06) << p.transpose();
    }
  }
  EXPECT_LT(geom::PolylineLength(wide), geom::PolylineLength(r.path) + 0.5);
  // A path that keeps the preferred clearance already comes back as it was, densified.
  const PlanResult open = MakeOmplPlanner(l, preferred)->Plan({2, 2}, {8, 2}, 3);
  ASSERT_TRUE(open.ok());
  for (const Vec2& p : WidenPath(l->grid, open.path, tight, preferred)) {
    EXPECT_GE(l->grid.ClearanceAt(p) + 1e-9, preferred) << p.transpose();
  }
}

}  // namespace
}  // namespace socnav::plan
