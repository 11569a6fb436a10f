#include "core/baselines/costmap.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "core/base/rng.h"

namespace socnav::baselines {
namespace {

// costmap_2d's formula, written out.
double Formula(double d, const CostmapParams& p) {
  if (d == 0) return 254;
  if (d <= p.inscribed_radius()) return 253;
  if (d > p.inflation_radius) return 0;
  return std::floor(252 * std::exp(-p.cost_scaling_factor * (d - p.inscribed_radius())));
}

TEST(Costmap, InflationCostFollowsCostmap2d) {
  CostmapParams p;  // the paper's: inflation 2.5 m, scaling 2.58, padding 0.05, robot 0.18
  EXPECT_DOUBLE_EQ(p.inscribed_radius(), 0.23);
  EXPECT_EQ(InflationCost(0.0, p), kLethalCost);
  EXPECT_EQ(InflationCost(0.05, p), kInscribedCost);
  EXPECT_EQ(InflationCost(0.23, p), kInscribedCost);
  for (double d : {0.25, 0.4, 0.7, 1.0, 1.5, 2.0, 2.49}) EXPECT_EQ(InflationCost(d, p), Formula(d, p)) << d;
  EXPECT_EQ(InflationCost(1.0, p), static_cast<int>(252 * std::exp(-2.58 * 0.77)));  // 34
  EXPECT_EQ(InflationCost(2.6, p), kFreeCost);
}

Result<std::shared_ptr<const layout::Layout>> Room() {
  return layout::ParseLayout(nlohmann::json::parse(R"({
    "name": "ROOM", "world": [10, 10], "walls": [{"box": [4, 4, 5, 5]}],
    "robot": {"routes": [{"start": {"centre": [1, 1], "radius": 0.1}, "goal": {"centre": [9, 9], "radius": 0.1}}]}
  })"), "room.json");
}

TEST(Costmap, StaticLayerIsTheInflatedGrid) {
  auto l = Room();
  ASSERT_TRUE(l.ok()) << l.status().message();
  CostmapParams p;
  Costmap cm(**l, p);
  const auto& g = (*l)->grid;
  int checked = 0;
  for (int iy = 0; iy < g.height; iy += 3) {
    for (int ix = 0; ix < g.width; ix += 3) {
      const double d = g.occupied[g.Index(ix, iy)] ? 0.0 : g.clearance[g.Index(ix, iy)];
      EXPECT_EQ(cm.StaticCost(ix, iy), Formula(d, p)) << ix << "," << iy;
      ++checked;
    }
  }
  EXPECT_GT(checked, 1000);
}

TEST(Costmap, LidarMarksInflateAndRaytracingClears) {
  auto l = Room();
  ASSERT_TRUE(l.ok());
  CostmapParams p;
  Costmap cm(**l, p);
  const auto& g = (*l)->grid;
  // Robot at (2, 8) facing +x; one beam straight ahead (a 2-beam scan of fov 0 would be degenerate, so use 3
  // beams over a tiny fov) hits at 1.5 m: a mark at (3.5, 8).
  const geom::Vec2 robot(2.0, 8.0);
  cm.UpdateFromScan(robot, 0.0, {10.0f, 1.5f, 10.0f}, 0.02, 10.0);
  cm.UpdateWindow(robot);
  const int mx = g.CellX(3.5), my = g.CellY(8.0);
  ASSERT_TRUE(cm.Marked(mx, my));
  EXPECT_EQ(cm.Cost(mx, my), kLethalCost);
  // Around the mark the cost follows the formula with the distance between cell centres (within the
  // cost table's quantum), while far from it only the static layer counts.
  for (int k : {3, 5, 8, 12, 20, 30}) {
    const double d = std::min<double>(k * g.resolution, g.clearance[g.Index(mx, my + k)]);
    EXPECT_NEAR(cm.Cost(mx, my + k), Formula(d, p), 1.5) << k;
  }
  EXPECT_EQ(cm.Cost(g.CellX(9.0), g.CellY(1.0)), cm.StaticCost(g.CellX(9.0), g.CellY(1.0)));
  // The mark moved away: the next scan sees past it, clearing the old cell and marking the new one.
  cm.UpdateFromScan(robot, 0.0, {10.0f, 2.2f, 10.0f}, 0.02, 10.0);
  cm.UpdateWindow(robot);
  EXPECT_FALSE(cm.Marked(mx, my));
  EXPECT_TRUE(cm.Marked(g.CellX(4.2), my));
  // Hits beyond obstacle_range (2.5 m) are not marked.
  cm.UpdateFromScan(robot, 0.0, {10.0f, 2.8f, 10.0f}, 0.02, 10.0);
  EXPECT_FALSE(cm.Marked(g.CellX(4.8), my));
  EXPECT_FALSE(cm.Marked(g.CellX(4.2), my));
}

// The floor (what the goal-directed search's landmark field is computed on) is never above Cost(), whatever
// the window and its marks, and equals it somewhere in every window (it is a floor, not a blanket zero).
TEST(Costmap, FloorCostsBoundTheCostsOfEveryWindow) {
  for (const char* name : {"WALLS-H", "REAL-HOME", "REAL-MARKET", "FLAT-1"}) {
    auto layout = layout::LoadNamed(name);
    ASSERT_TRUE(layout.ok()) << layout.status().message();
    const layout::Layout& l = **layout;
    Costmap cm(l, CostmapParams{});
    const layout::Grid& g = l.grid;
    Rng rng(12345);
    auto uniform = [&](double lo, double hi) { return rng.Uniform(lo, hi); };
    long equal = 0, cells = 0;
    for (int trial = 0; trial < 30; ++trial) {
      geom::Vec2 a;
      do {
        a = geom::Vec2(uniform(l.world_min.x(), l.world_max.x()), uniform(l.world_min.y(), l.world_max.y()));
      } while (g.ClearanceAt(a) < 0.2);
      std::vector<float> ranges(128);
      for (float& r : ranges) r = static_cast<float>(uniform(0.2, 4.0));
      if (trial % 3 == 0) cm.ClearObstacles();
      cm.UpdateFromScan(a, uniform(-M_PI, M_PI), ranges, 4.7, 10.0);
      cm.UpdateWindow(a);
      for (int iy = 0; iy < g.height; ++iy) {
        for (int ix = 0; ix < g.width; ++ix) {
          const uint8_t floor = cm.floor_costs()[g.Index(ix, iy)];
          ASSERT_LE(floor, cm.Cost(ix, iy)) << name << " trial " << trial << " cell " << ix << ", " << iy;
          if (cm.InWindow(ix, iy)) {
            ++cells;
            equal += floor == cm.Cost(ix, iy);
          }
        }
      }
    }
    EXPECT_GT(equal, cells / 4) << name;
  }
}


// UpdateFromScan skips the samples of a beam in blocks without marks; it must leave exactly the reference's
// marks: random walks of scans on shipped layouts (short and long beams, beams past the map's edge, marks
// that persist for many scans and marks cleared by the next one), every cell compared after every scan.
TEST(Costmap, ScanMarksMatchTheReference) {
  long cleared = 0, compared = 0;
  for (const char* name : {"WALLS-H", "REAL-HOME", "PROC-1"}) {
    auto layout = layout::LoadNamed(name);
    ASSERT_TRUE(layout.ok()) << layout.status().message();
    const layout::Layout& l = **layout;
    const layout::Grid& g = l.grid;
    Costmap fast(l, CostmapParams{}), ref(l, CostmapParams{});
    Rng rng(777);
    geom::Vec2 a = l.world_min;
    for (int trial = 0; trial < 400; ++trial) {
      if (trial % 50 == 0) {
        fast.ClearObstacles();
        ref.ClearObstacles();
        do {
          a = geom::Vec2(rng.Uniform(l.world_min.x(), l.world_max.x()), rng.Uniform(l.world_min.y(), l.world_max.y()));
        } while (g.ClearanceAt(a) < 0.2);
      } else {
        // A step of up to a cell and a half, sometimes off the world.
        a += geom::Vec2(rng.Uniform(-0.07, 0.07), rng.Uniform(-0.07, 0.07));
      }
      const int beams = trial % 2 ? 128 : 37;
      std::vector<float> ranges(beams);
      for (float& r : ranges) r = static_cast<float>(rng.Uniform() < 0.2 ? 10.0 : rng.Uniform(0.01, 4.0));
      const double heading = rng.Uniform(-M_PI, M_PI), fov = trial % 3 ? 4.7 : 2 * M_PI;
      std::vector<uint8_t> before(g.occupied.size());
      for (int iy = 0; iy < g.height; ++iy) {
        for (int ix = 0; ix < g.width; ++ix) before[g.Index(ix, iy)] = ref.Marked(ix, iy);
      }
      fast.UpdateFromScan(a, heading, ranges, fov, 10.0);
      ref.UpdateFromScanReference(a, heading, ranges, fov, 10.0);
      for (int iy = 0; iy < g.height; ++iy) {
        for (int ix = 0; ix < g.width; ++ix) {
          ASSERT_EQ(fast.Marked(ix, iy), ref.Marked(ix, iy)) << name << " trial " << trial << " cell " << ix << ", " << iy;
          cleared += before[g.Index(ix, iy)] && !ref.Marked(ix, iy);
        }
      }
      ++compared;
      fast.UpdateWindow(a);
      ref.UpdateWindowReference(a);
      ASSERT_EQ(fast.window_costs(), ref.window_costs()) << name << " trial " << trial;
    }
  }
  // The scans did clear marks, several a scan.
  EXPECT_GT(cleared, compared * 5) << cleared << " marks cleared in " << compared << " scans";
}


// The inline cell formulae (a product with the reciprocal, the division near integers) give the Grid's
// cells everywhere, on and next to cell boundaries included.
TEST(Costmap, InlineCellFormulaeAreTheGrids) {
  auto layout = layout::LoadNamed("WALLS-H");
  ASSERT_TRUE(layout.ok()) << layout.status().message();
  const layout::Grid& g = (*layout)->grid;
  Costmap cm(**layout, CostmapParams{});
  Rng rng(99);
  // Points where the product alone gives another cell than the division: the fallback is what keeps them.
  long product_differs = 0;
  auto product_cell = [&](double x) { return static_cast<int>(std::floor((x - g.origin.x()) * (1.0 / g.resolution))); };
  for (int k = -400; k <= 800; ++k) {
    for (double off : {0.0, 1e-12, -1e-12, 1e-15, -1e-15, 0.3, -0.3}) {
      const double x = g.origin.x() + (k + off) * g.resolution, y = g.origin.y() + k * g.resolution + off;
      ASSERT_EQ(cm.CellXOf(x), g.CellX(x)) << x;
      ASSERT_EQ(cm.CellYOf(y), g.CellY(y)) << y;
      ASSERT_EQ(cm.CellXOf(std::nextafter(x, 1e9)), g.CellX(std::nextafter(x, 1e9)));
      ASSERT_EQ(cm.CellXOf(std::nextafter(x, -1e9)), g.CellX(std::nextafter(x, -1e9)));
      for (double p : {x, std::nextafter(x, 1e9), std::nextafter(x, -1e9)}) product_differs += product_cell(p) != g.CellX(p);
    }
  }
  for (int i = 0; i < 200000; ++i) {
    const double x = rng.Uniform(-30.0, 60.0);
    ASSERT_EQ(cm.CellXOf(x), g.CellX(x)) << x;
    ASSERT_EQ(cm.CellYOf(x), g.CellY(x)) << x;
  }
  EXPECT_GT(product_differs, 0) << "no tested point needs the division: the test does not exercise it";
}

}  // namespace
}  // namespace socnav::baselines
