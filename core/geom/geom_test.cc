#include "core/geom/geom.h"

#include <gtest/gtest.h>

namespace socnav::geom {
namespace {

TEST(Geom, RaySegmentHitsAtAnalyticDistance) {
  auto t = RaySegment({0, 0}, {1, 0}, {3, -1}, {3, 1});
  ASSERT_TRUE(t.has_value());
  EXPECT_NEAR(*t, 3.0, 1e-12);
  EXPECT_FALSE(RaySegment({0, 0}, {-1, 0}, {3, -1}, {3, 1}).has_value());
}

TEST(Geom, RayCircleFromOutsideAndInside) {
  auto t = RayCircle({0, 0}, {1, 0}, {5, 0}, 1.0);
  ASSERT_TRUE(t.has_value());
  EXPECT_NEAR(*t, 4.0, 1e-12);
  EXPECT_EQ(*RayCircle({5, 0}, {1, 0}, {5, 0}, 1.0), 0.0);
  EXPECT_FALSE(RayCircle({0, 0}, {0, 1}, {5, 0}, 1.0).has_value());
}

TEST(Geom, ResampleKeepsSpacingAndEnd) {
  auto pts = ResamplePolyline({{0, 0}, {2.5, 0}, {2.5, 2.5}}, 1.0);
  ASSERT_EQ(pts.size(), 6u);
  EXPECT_NEAR((pts[1] - pts[0]).norm(), 1.0, 1e-9);
  EXPECT_NEAR(pts[3].x(), 2.5, 1e-9);
  EXPECT_NEAR(pts[3].y(), 0.5, 1e-9);
  EXPECT_NEAR((pts.back() - Vec2(2.5, 2.5)).norm(), 0.0, 1e-12);
}

TEST(Geom, PolygonAreaAndContainment) {
  Polygon square = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  EXPECT_DOUBLE_EQ(SignedArea(square), 1.0);
  EXPECT_TRUE(PointInPolygon({0.5, 0.5}, square));
  EXPECT_FALSE(PointInPolygon({1.5, 0.5}, square));
  EXPECT_NEAR(WrapAngle(3 * M_PI), M_PI, 1e-12);
}

}  // namespace
}  // namespace socnav::geom
