#include "core/sim/sim.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include <box2d/box2d.h>

namespace socnav::sim {

// ---------------------------------------------------------------------------------------------------------
double StepDiffDrive(DiffDriveState* s, double v_cmd, double w_cmd, const DiffDriveLimits& lim, double dt,
                     int substeps) {
  v_cmd = std::clamp(v_cmd, lim.v_min, lim.v_max);
  w_cmd = std::clamp(w_cmd, -lim.w_max, lim.w_max);
  const double h = dt / substeps;
  double travelled = 0.0;
  for (int k = 0; k < substeps; ++k) {
    s->v += std::clamp(v_cmd - s->v, -lim.accel_v * h, lim.accel_v * h);
    s->w += std::clamp(w_cmd - s->w, -lim.accel_w * h, lim.accel_w * h);
    const double th = s->heading;
    if (std::abs(s->w) > 1e-9) {
      const double r = s->v / s->w;
      s->position += Vec2(r * (std::sin(th + s->w * h) - std::sin(th)), -r * (std::cos(th + s->w * h) - std::cos(th)));
    } else {
      s->position += Vec2(s->v * h * std::cos(th), s->v * h * std::sin(th));
    }
    s->heading = geom::WrapAngle(th + s->w * h);
    travelled += std::abs(s->v) * h;
  }
  return travelled;
}

// ---------------------------------------------------------------------------------------------------------
namespace {
constexpr uintptr_t kWallTag = 1, kPedTag = 2;

// Contacts come from broad-phase queries around the robot (the world is never stepped), so fixtures need
// no collision filter, only the tag that names what they are.
void Attach(b2Body* body, const b2Shape& shape, uintptr_t tag) {
  b2FixtureDef fd;
  fd.shape = &shape;
  fd.userData.pointer = tag;
  body->CreateFixture(&fd);
}
const b2Vec2 kParked(-1.0e4f, -1.0e4f);
constexpr double kNearMargin = 0.5;  // m beyond touching within which a pedestrian is placed in the world
}  // namespace

struct ContactWorld::Impl {
  b2World world{b2Vec2(0.0f, 0.0f)};
  b2Body* robot = nullptr;
  std::vector<b2Body*> pedestrians;
  std::vector<bool> parked;
  double robot_radius = 0.0, pedestrian_radius = 0.0;
};

ContactWorld::ContactWorld(const layout::Layout& layout, double robot_radius, double pedestrian_radius,
                           int max_pedestrians)
    : impl_(std::make_unique<Impl>()) {
  impl_->robot_radius = robot_radius;
  impl_->pedestrian_radius = pedestrian_radius;
  b2World& world = impl_->world;
  b2BodyDef wall_def;
  b2Body* walls = world.CreateBody(&wall_def);
  for (const auto& poly : layout.outlines) {
    std::vector<b2Vec2> v;
    for (const auto& p : poly) {
      b2Vec2 q(static_cast<float>(p.x()), static_cast<float>(p.y()));
      // Box2D rejects vertices closer than its linear slop; the outline loses nothing visible.
      if (v.empty() || b2Distance(v.back(), q) > 0.01f) v.push_back(q);
    }
    while (v.size() > 2 && b2Distance(v.back(), v.front()) <= 0.01f) v.pop_back();
    if (v.size() < 3) continue;
    // One fixture per edge (one broad-phase proxy each, so that a query names the edge it found), one-sided
    // with its neighbours as ghost vertices like a chain loop: the free side of an outline edge is its right.
    const int n = static_cast<int>(v.size());
    for (int k = 0; k < n; ++k) {
      b2EdgeShape edge;
      edge.SetOneSided(v[(k + n - 1) % n], v[k], v[(k + 1) % n], v[(k + 2) % n]);
      Attach(walls, edge, kWallTag);
    }
  }
  b2BodyDef robot_def;
  robot_def.type = b2_dynamicBody;
  robot_def.fixedRotation = true;
  robot_def.allowSleep = false;
  impl_->robot = world.CreateBody(&robot_def);
  b2CircleShape robot_shape;
  robot_shape.m_radius = static_cast<float>(robot_radius);
  Attach(impl_->robot, robot_shape, 0);
  b2CircleShape ped_shape;
  ped_shape.m_radius = static_cast<float>(pedestrian_radius);
  for (int i = 0; i < max_pedestrians; ++i) {
    b2BodyDef pd;
    pd.type = b2_kinematicBody;
    pd.position = kParked;
    b2Body* body = world.CreateBody(&pd);
    Attach(body, ped_shape, kPedTag);
    impl_->pedestrians.push_back(body);
    impl_->parked.push_back(true);
  }
}

ContactWorld::~ContactWorld() = default;

void ContactWorld::SetPoses(const Vec2& robot, double heading, const Vec2* peds, int count) {
  impl_->robot->SetTransform(b2Vec2(static_cast<float>(robot.x()), static_cast<float>(robot.y())),
                             static_cast<float>(heading));
  // Only pedestrians that could touch the robot are placed; the others stay parked far away, which saves
  // the broad phase most of its work.
  const double near = impl_->robot_radius + impl_->pedestrian_radius + kNearMargin;
  for (int i = 0; i < static_cast<int>(impl_->pedestrians.size()); ++i) {
    if (i < count && (peds[i] - robot).squaredNorm() < near * near) {
      impl_->pedestrians[i]->SetTransform(b2Vec2(static_cast<float>(peds[i].x()), static_cast<float>(peds[i].y())), 0.0f);
      impl_->parked[i] = false;
    } else if (!impl_->parked[i]) {
      impl_->pedestrians[i]->SetTransform(kParked, 0.0f);
      impl_->parked[i] = true;
    }
  }
}

namespace {

// Collects what overlaps the robot among the fixtures whose boxes touch its box.
class OverlapQuery : public b2QueryCallback {
 public:
  explicit OverlapQuery(b2Fixture* robot) : robot_(robot), robot_xf_(robot->GetBody()->GetTransform()) {}

  bool ReportFixture(b2Fixture* f) override {
    if (f == robot_) return true;
    const uintptr_t tag = f->GetUserData().pointer;
    if (tag == kWallTag && found_ != Contact::kNone) return true;  // a wall is known; only a pedestrian matters now
    if (b2TestOverlap(f->GetShape(), 0, robot_->GetShape(), 0, f->GetBody()->GetTransform(), robot_xf_)) {
      if (tag == kPedTag) {
        found_ = Contact::kPedestrian;
        return false;  // nothing outranks it
      }
      found_ = Contact::kObstacle;
    }
    return true;
  }
  Contact found() const { return found_; }

 private:
  b2Fixture* robot_;
  b2Transform robot_xf_;
  Contact found_ = Contact::kNone;
};

}  // namespace

Contact ContactWorld::Update() {
  // The broad phase moved every proxy when its pose was set: query it around the robot and test the shapes
  // found exactly (no solver step: the kinematics and ORCA own the motion).
  b2Fixture* robot = impl_->robot->GetFixtureList();
  OverlapQuery query(robot);
  b2AABB box;
  const b2Vec2 c = impl_->robot->GetPosition();
  const float r = robot->GetShape()->m_radius;
  box.lowerBound = b2Vec2(c.x - r, c.y - r);
  box.upperBound = b2Vec2(c.x + r, c.y + r);
  impl_->world.QueryAABB(&query, box);
  return query.found();
}

// ---------------------------------------------------------------------------------------------------------
Lidar::Lidar(const layout::Layout& layout, int beams, double fov, double range)
    : beams_(beams), fov_(fov), range_(range), step_(fov / (beams - 1)) {
  for (const auto& s : layout.segments) {
    Edge e;
    e.a = s.a;
    e.b = s.b;
    const Vec2 d = s.b - s.a;
    e.normal = Vec2(d.y(), -d.x()).normalized();
    e.lo = s.a.cwiseMin(s.b);
    e.hi = s.a.cwiseMax(s.b);
    edges_.push_back(e);
  }
  for (int i = 0; i < beams; ++i) {
    beam_angle_.push_back(-0.5 * fov + i * step_);
    beam_cos_.push_back(std::cos(beam_angle_.back()));
    beam_sin_.push_back(std::sin(beam_angle_.back()));
  }
}

namespace {

// atan(t) = t * P(t^2) on [0, 1], P of degree 4 interpolating atan(sqrt(s)) / sqrt(s) at Chebyshev nodes
// (within 2e-5 rad), then the octant. A beam is 0.037 rad at the default 128 beams over 270 degrees.
inline double FastAtan2(double y, double x) {
  const double ax = std::abs(x), ay = std::abs(y);
  const double big = std::max(ax, ay), small = std::min(ax, ay);
  if (!(big > 0.0) || !std::isfinite(big)) return std::atan2(y, x);
  const double t = small / big, s = t * t;
  const double q = 0.9999647984014696 +
                   s * (-0.3315446193087253 + s * (0.1844635575090825 + s * (-0.0907520179246921 + s * 0.023286007732994808)));
  double a = t * q;
  if (ay > ax) a = 0.5 * M_PI - a;
  if (x < 0.0) a = M_PI - a;
  return y < 0.0 ? -a : a;
}

}  // namespace

namespace detail {
double ApproxAtan2(double y, double x) { return FastAtan2(y, x); }
}  // namespace detail


void Lidar::Scan(const Vec2& p, double heading, const Vec2* discs, int disc_count, double disc_radius,
                 float* out) const {
  ScanWith<false>(p, heading, discs, disc_count, disc_radius, out);
}

void Lidar::ScanReference(const Vec2& p, double heading, const Vec2* discs, int disc_count, double disc_radius,
                          float* out) const {
  ScanWith<true>(p, heading, discs, disc_count, disc_radius, out);
}

template <bool kExactAngles>
void Lidar::ScanWith(const Vec2& p, double heading, const Vec2* discs, int disc_count, double disc_radius,
                     float* out) const {
  std::fill(out, out + beams_, static_cast<float>(range_));
  // World-frame beam directions.
  Vec2 dirs[512];
  const double c = std::cos(heading), s = std::sin(heading);
  for (int i = 0; i < beams_; ++i) {
    const double ca = beam_cos_[i], sa = beam_sin_[i];
    dirs[i] = Vec2(c * ca - s * sa, s * ca + c * sa);
  }
  const double half = 0.5 * fov_;
  // Calls fn(i) for beams whose angle (relative to heading) lies in [lo, lo + span], span in [0, pi], widened by
  // one beam each side (the exact hit test decides).
  auto for_beams = [&](double lo, double span, auto&& fn) {
    auto run = [&](double a, double b) {
      if (b < -half - step_ || a > half + step_) return;
      const int i0 = std::max(0, static_cast<int>(std::floor((a + half) / step_)) - 1);
      const int i1 = std::min(beams_ - 1, static_cast<int>(std::ceil((b + half) / step_)) + 1);
      for (int i = i0; i <= i1; ++i) fn(i);
    };
    const double hi = lo + span;
    if (hi > M_PI) {
      run(lo, M_PI);
      run(-M_PI, hi - 2.0 * M_PI);
    } else {
      run(lo, hi);
    }
  };
  // One edge's beams: the exact hit test, where the edge can still be the nearest hit. A beam's hit on an edge
  // lies on it, so it is no nearer than the edge's distance `near`: a beam whose range is already within
  // `near` (less 1e-9 m for rounding) keeps it. The ranges do not depend on the edges' order (each is the
  // float of the least hit), so the fast path takes the nearer edges first, and their hits cull the rest.
  auto edge_beams = [&](const Edge& e, const Vec2& da, double near) {
    const Vec2 db = e.b - p;
    double fa, span;
    if constexpr (kExactAngles) {
      fa = geom::WrapAngle(std::atan2(da.y(), da.x()) - heading);
      span = geom::WrapAngle(std::atan2(db.y(), db.x()) - heading - fa);
    } else {
      fa = geom::WrapAngle(FastAtan2(da.y(), da.x()) - heading);
      span = geom::WrapAngle(FastAtan2(db.y(), db.x()) - heading - fa);
      // A span near +-pi (the position almost on the edge's line, between its ends) could change sign with
      // the approximation and select the other half of the circle: those take the exact angles.
      if (std::abs(span) > M_PI - 1e-3) {
        fa = geom::WrapAngle(std::atan2(da.y(), da.x()) - heading);
        span = geom::WrapAngle(std::atan2(db.y(), db.x()) - heading - fa);
      }
    }
    const double lo = span >= 0.0 ? fa : geom::WrapAngle(fa + span);
    const Vec2 ed = e.b - e.a;
    const double cull = near - 1e-9;
    for_beams(lo, std::abs(span), [&](int i) {
      if (!kExactAngles && out[i] <= cull) return;
      const double denom = geom::Cross(dirs[i], ed);
      if (std::abs(denom) < 1e-12) return;
      const double t = geom::Cross(da, ed) / denom;
      const double u = geom::Cross(da, dirs[i]) / denom;
      if (t >= 0.0 && u >= 0.0 && u <= 1.0 && t < out[i]) out[i] = static_cast<float>(t);
    });
  };
  thread_local std::vector<std::pair<double, int>> order;
  order.clear();
  for (int k = 0; k < static_cast<int>(edges_.size()); ++k) {
    const Edge& e = edges_[k];
    if (e.lo.x() > p.x() + range_ || e.hi.x() < p.x() - range_ || e.lo.y() > p.y() + range_ ||
        e.hi.y() < p.y() - range_) continue;
    const Vec2 da = e.a - p;
    if (-da.dot(e.normal) <= 0.0) continue;  // facing away (or edge-on)
    if constexpr (kExactAngles) {
      edge_beams(e, da, 0.0);
    } else {
      order.emplace_back(geom::DistanceToSegment(p, e.a, e.b), k);
    }
  }
  if constexpr (!kExactAngles) {
    std::sort(order.begin(), order.end());
    for (const auto& [near, k] : order) edge_beams(edges_[k], edges_[k].a - p, near);
  }
  for (int k = 0; k < disc_count; ++k) {
    const Vec2 d = discs[k] - p;
    const double dist = d.norm();
    if (dist - disc_radius > range_) continue;
    if (dist <= disc_radius) {
      std::fill(out, out + beams_, 0.0f);
      return;
    }
    const double hw = std::asin(disc_radius / dist);
    const double centre =
        geom::WrapAngle((kExactAngles ? std::atan2(d.y(), d.x()) : FastAtan2(d.y(), d.x())) - heading);
    const double cull = dist - disc_radius - 1e-9;  // no hit on the disc is nearer than its surface
    for_beams(geom::WrapAngle(centre - hw), 2.0 * hw, [&](int i) {
      if (!kExactAngles && out[i] <= cull) return;
      const double b = -d.dot(dirs[i]);
      if (b >= 0.0) return;
      const double disc2 = b * b - (dist * dist - disc_radius * disc_radius);
      if (disc2 < 0.0) return;
      const double t = -b - std::sqrt(disc2);
      if (t < out[i]) out[i] = static_cast<float>(t);
    });
  }
}

}  // namespace socnav::sim
