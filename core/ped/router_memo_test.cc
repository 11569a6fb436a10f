// PedestrianRouter's remembered carrot walks and nearest field cells: on every shipped test layout, the carrot
// and the distance for random positions and end areas are the worked-out ones, cold (first query of a cell)
// and warm (read back).
#include <cmath>

#include <gtest/gtest.h>

#include "core/base/rng.h"
#include "core/layout/layout.h"
#include "core/ped/router.h"

namespace socnav::ped {
namespace {

using geom::Vec2;

TEST(RouterMemo, RememberedCarrotsAreTheWalkedOnes) {
  for (const char* name : {"WALLS-A", "WALLS-H", "WALLS-I", "CIRCLE"}) {
    auto l = layout::LoadNamed(name);
    ASSERT_TRUE(l.ok()) << l.status().message();
    PedestrianRouter walked(*l, 0.35), memo(*l, 0.35);
    walked.set_memoised(false);
    ASSERT_GT(memo.num_ends(), 0) << name;
    Rng rng(3);
    int away = 0, near_walls = 0;
    for (int pass = 0; pass < 2; ++pass) {  // the second pass reads what the first remembered
      Rng points(5);
      for (int i = 0; i < 2000; ++i) {
        const Vec2 p(points.Uniform((*l)->world_min.x(), (*l)->world_max.x()),
                     points.Uniform((*l)->world_min.y(), (*l)->world_max.y()));
        const int end = static_cast<int>(points.Index(memo.num_ends()));
        const Vec2 goal(1e3, 1e3);  // marks "the goal" in the answer
        const Vec2 a = walked.Carrot(p, end, goal), b = memo.Carrot(p, end, goal);
        ASSERT_EQ(a, b) << name << " pass " << pass << " point " << i;
        away += a != goal;
        // Within the field's clearance of a wall, the distance is the nearest finite cell's (remembered).
        const double da = walked.Distance(p, end), db = memo.Distance(p, end);
        ASSERT_TRUE(da == db || (std::isinf(da) && std::isinf(db))) << name << " point " << i;
        near_walls += (*l)->Clearance(p) < 0.3 && std::isfinite(da);
      }
    }
    EXPECT_GT(away, 200) << name;  // most queries walked down a field
    EXPECT_GT(near_walls, 20) << name;  // and some were answered by a cell beside their own
  }
}

// The walks worked out when the router is built: from every cell of the grid, to every end area, the carrot
// is the one walked step by step.
TEST(RouterMemo, EveryCellsWorkedOutWalkIsTheWalkedOne) {
  for (const char* name : {"WALLS-H", "REAL-HOME", "FLAT-3"}) {
    auto l = layout::LoadNamed(name);
    ASSERT_TRUE(l.ok()) << l.status().message();
    PedestrianRouter walked(*l, 0.35), memo(*l, 0.35);
    walked.set_memoised(false);
    const layout::Grid& g = (*l)->grid;
    const Vec2 goal(1e3, 1e3);
    long away = 0;
    for (int end = 0; end < memo.num_ends(); ++end) {
      for (int y = 0; y < g.height; ++y) {
        for (int x = 0; x < g.width; ++x) {
          const Vec2 p = g.CellCentre(x, y);
          const Vec2 a = walked.Carrot(p, end, goal), b = memo.Carrot(p, end, goal);
          ASSERT_EQ(a, b) << name << " end " << end << " cell (" << x << ", " << y << ")";
          away += a != goal;
        }
      }
    }
    EXPECT_GT(away, static_cast<long>(g.width) * g.height / 4) << name;  // most cells walked down a field
  }
}

}  // namespace
}  // namespace socnav::ped
