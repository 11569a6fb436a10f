// The physical world of an episode: a differential-drive robot, a Box2D contact world, and a lidar.
#pragma once

#include <memory>
#include <vector>

#include "core/geom/geom.h"
#include "core/layout/layout.h"

namespace socnav::sim {

using geom::Vec2;

// ---------------------------------------------------------------------------------------------------------
// Differential drive: the command (v, w) goes through a velocity controller that limits acceleration, and the
// pose follows the exact arc of each substep.
struct DiffDriveLimits {
  double v_min = -0.2, v_max = 1.0;  // m/s
  double w_max = 0.5;                // rad/s
  double accel_v = 2.5;              // m/s^2, > 0
  double accel_w = 4.0;              // rad/s^2, > 0
};

struct DiffDriveState {
  Vec2 position = Vec2::Zero();
  double heading = 0.0;  // rad
  double v = 0.0;        // m/s, actual
  double w = 0.0;        // rad/s, actual
};

// Advances `state` by `dt` seconds in `substeps` equal substeps towards command (v_cmd, w_cmd), which is first
// clipped to the limits. Returns the distance travelled.
double StepDiffDrive(DiffDriveState* state, double v_cmd, double w_cmd, const DiffDriveLimits& limits, double dt,
                     int substeps);

// ---------------------------------------------------------------------------------------------------------
// Box2D contact world. Walls are static one-sided edges, the robot a dynamic disc, pedestrians kinematic discs.
// Poses are set from outside (the kinematics and ORCA own the motion); Box2D's broad phase and shape overlap
// tests find the contacts.
enum class Contact { kNone, kPedestrian, kObstacle };

class ContactWorld {
 public:
  ContactWorld(const layout::Layout& layout, double robot_radius, double pedestrian_radius, int max_pedestrians);
  ~ContactWorld();
  ContactWorld(const ContactWorld&) = delete;
  ContactWorld& operator=(const ContactWorld&) = delete;

  // Sets the robot's and the first `count` pedestrians' positions (the others are parked far away).
  void SetPoses(const Vec2& robot, double heading, const Vec2* pedestrians, int count);
  // The robot's contact for the poses set (touching counts). A pedestrian contact wins over an obstacle one.
  Contact Update();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// ---------------------------------------------------------------------------------------------------------
namespace detail {
// atan2(y, x) to within 2e-5 rad (std::atan2 for the zero vector, whose direction is undefined, and for
// non-finite input): Lidar::Scan's beam intervals.
double ApproxAtan2(double y, double x);
}  // namespace detail

// Lidar: `beams` rays over `fov` centred on the heading, beam i at -fov/2 + i * fov / (beams - 1), max range
// `range`, against wall edges and pedestrian discs. Each edge and disc is tested only against the beams inside
// its angular span, and edges facing away from the sensor are skipped.
class Lidar {
 public:
  // beams in [2, 512].
  Lidar(const layout::Layout& layout, int beams, double fov, double range);

  // Writes `beams` ranges (m) seen from pose (position, heading) into out.
  void Scan(const Vec2& position, double heading, const Vec2* discs, int disc_count, double disc_radius,
            float* out) const;
  // The same scan, plainly: std::atan2 for the beam intervals and every edge's beams tested in the edges'
  // order. Scan approximates the angles (to within 2e-5 rad: its intervals are a beam wider each side than the
  // exact ones, and every beam's hit test is exact) and skips beams already nearer than an edge or disc; both
  // write the same ranges (sim_test checks it on every shipped layout).
  void ScanReference(const Vec2& position, double heading, const Vec2* discs, int disc_count, double disc_radius,
                     float* out) const;

  int beams() const { return beams_; }
  double fov() const { return fov_; }
  double range() const { return range_; }

 private:
  struct Edge {
    Vec2 a, b;
    Vec2 normal;  // outward; edges of counter-clockwise polygons face their right-hand side
    Vec2 lo, hi;  // bounding box
  };
  template <bool kExactAngles>
  void ScanWith(const Vec2& position, double heading, const Vec2* discs, int disc_count, double disc_radius,
                float* out) const;

  int beams_;
  double fov_, range_, step_;
  std::vector<Edge> edges_;
  std::vector<double> beam_angle_, beam_cos_, beam_sin_;  // relative to the heading
};

}  // namespace socnav::sim
