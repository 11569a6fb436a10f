// Plane geometry for socnav: points, segments, polygons. Units are metres and radians.
#pragma once

#include <cmath>
#include <optional>
#include <vector>

#include <Eigen/Core>

namespace socnav::geom {

using Vec2 = Eigen::Vector2d;

// A polygon as its vertices in order; closed implicitly (last vertex joins the first).
using Polygon = std::vector<Vec2>;

struct Segment {
  Vec2 a, b;
};

inline double Cross(const Vec2& u, const Vec2& v) { return u.x() * v.y() - u.y() * v.x(); }

// Wraps an angle to (-pi, pi].
inline double WrapAngle(double a) {
  if (a > -M_PI && a <= M_PI) return a;
  if (a > M_PI && a <= 3.0 * M_PI) return a - 2.0 * M_PI;
  if (a > -3.0 * M_PI && a <= -M_PI) return a + 2.0 * M_PI;
  a = std::fmod(a + M_PI, 2.0 * M_PI);
  if (a <= 0.0) a += 2.0 * M_PI;
  return a - M_PI;
}

// Signed area: positive when the vertices run counter-clockwise.
double SignedArea(const Polygon& poly);

// Distance from p to the closed segment [a, b].
double DistanceToSegment(const Vec2& p, const Vec2& a, const Vec2& b);

// Even-odd rule; points on the boundary may go either way.
bool PointInPolygon(const Vec2& p, const Polygon& poly);

// Smallest t >= 0 with origin + t * dir on segment [a, b], if any. `dir` need not be unit length.
std::optional<double> RaySegment(const Vec2& origin, const Vec2& dir, const Vec2& a, const Vec2& b);

// Smallest t >= 0 with |origin + t * dir - centre| = radius, for unit `dir`; 0 when origin is inside.
std::optional<double> RayCircle(const Vec2& origin, const Vec2& dir, const Vec2& centre, double radius);

// Whether segments [a, b] and [c, d] intersect (touching counts).
bool SegmentsIntersect(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d);

// Total length of a polyline.
double PolylineLength(const std::vector<Vec2>& points);

// Points along the polyline every `spacing` metres from its start, always ending with its last point.
std::vector<Vec2> ResamplePolyline(const std::vector<Vec2>& points, double spacing);

}  // namespace socnav::geom
