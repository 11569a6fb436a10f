#include "core/geom/geom.h"

#include <algorithm>

namespace socnav::geom {

double SignedArea(const Polygon& poly) {
  double twice = 0.0;
  for (size_t i = 0, n = poly.size(); i < n; ++i) twice += Cross(poly[i], poly[(i + 1) % n]);
  return 0.5 * twice;
}

double DistanceToSegment(const Vec2& p, const Vec2& a, const Vec2& b) {
  const Vec2 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0.0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

bool PointInPolygon(const Vec2& p, const Polygon& poly) {
  bool inside = false;
  for (size_t i = 0, n = poly.size(), j = n - 1; i < n; j = i++) {
    const Vec2& u = poly[i];
    const Vec2& v = poly[j];
    if ((u.y() > p.y()) != (v.y() > p.y()) &&
        p.x() < (v.x() - u.x()) * (p.y() - u.y()) / (v.y() - u.y()) + u.x()) {
      inside = !inside;
    }
  }
  return inside;
}

std::optional<double> RaySegment(const Vec2& origin, const Vec2& dir, const Vec2& a, const Vec2& b) {
  const Vec2 e = b - a;
  const double denom = Cross(dir, e);
  if (std::abs(denom) < 1e-12) return std::nullopt;  // parallel: grazing rays see the segment's ends
  const Vec2 w = a - origin;
  const double t = Cross(w, e) / denom;
  const double s = Cross(w, dir) / denom;
  if (t < 0.0 || s < 0.0 || s > 1.0) return std::nullopt;
  return t;
}

std::optional<double> RayCircle(const Vec2& origin, const Vec2& dir, const Vec2& centre, double radius) {
  const Vec2 oc = origin - centre;
  const double c = oc.squaredNorm() - radius * radius;
  if (c <= 0.0) return 0.0;
  const double b = oc.dot(dir);
  if (b >= 0.0) return std::nullopt;
  const double disc = b * b - c;
  if (disc < 0.0) return std::nullopt;
  return -b - std::sqrt(disc);
}

bool SegmentsIntersect(const Vec2& a, const Vec2& b, const Vec2& c, const Vec2& d) {
  auto orient = [](const Vec2& p, const Vec2& q, const Vec2& r) { return Cross(q - p, r - p); };
  auto on_segment = [](const Vec2& p, const Vec2& q, const Vec2& r) {
    return std::min(p.x(), q.x()) - 1e-12 <= r.x() && r.x() <= std::max(p.x(), q.x()) + 1e-12 &&
           std::min(p.y(), q.y()) - 1e-12 <= r.y() && r.y() <= std::max(p.y(), q.y()) + 1e-12;
  };
  const double d1 = orient(c, d, a), d2 = orient(c, d, b), d3 = orient(a, b, c), d4 = orient(a, b, d);
  if (((d1 > 0 && d2 < 0) || (d1 < 0 && d2 > 0)) && ((d3 > 0 && d4 < 0) || (d3 < 0 && d4 > 0))) return true;
  if (d1 == 0 && on_segment(c, d, a)) return true;
  if (d2 == 0 && on_segment(c, d, b)) return true;
  if (d3 == 0 && on_segment(a, b, c)) return true;
  if (d4 == 0 && on_segment(a, b, d)) return true;
  return false;
}

double PolylineLength(const std::vector<Vec2>& points) {
  double len = 0.0;
  for (size_t i = 1; i < points.size(); ++i) len += (points[i] - points[i - 1]).norm();
  return len;
}

std::vector<Vec2> ResamplePolyline(const std::vector<Vec2>& points, double spacing) {
  std::vector<Vec2> out;
  if (points.empty()) return out;
  out.push_back(points.front());
  double carried = 0.0;  // distance walked since the last emitted point
  for (size_t i = 1; i < points.size(); ++i) {
    const Vec2 a = points[i - 1];
    const Vec2 seg = points[i] - a;
    const double len = seg.norm();
    double at = spacing - carried;  // position along this segment of the next point
    while (at <= len) {
      out.push_back(a + seg * (at / len));
      at += spacing;
    }
    carried = len - (at - spacing);
  }
  if ((out.back() - points.back()).norm() <= 1e-9) {
    out.back() = points.back();
  } else {
    // A last point closer than a third of the spacing replaces the previous one rather than crowding it.
    if (out.size() > 1 && (out.back() - points.back()).norm() < spacing / 3.0) out.back() = points.back();
    else out.push_back(points.back());
  }
  return out;
}

}  // namespace socnav::geom
