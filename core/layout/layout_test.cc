#include "core/layout/layout.h"

#include <gtest/gtest.h>

namespace socnav::layout {
namespace {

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

}  // namespace
}  // namespace socnav::layout
