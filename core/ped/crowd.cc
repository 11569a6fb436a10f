#include "core/ped/crowd.h"

#include <algorithm>
#include <cmath>

namespace socnav::ped {

using geom::Vec2;

namespace {
constexpr int kSpawnAttempts = 200;   // per pedestrian
constexpr int kCarrotRefresh = 4;     // steps between carrot updates (cheap enough, and smooth)
constexpr double kProgress = 0.3;     // m towards the goal that counts as progress

}  // namespace

Crowd::Crowd(const layout::Layout& layout, const PedestrianRouter& router, const OrcaObstacles& obstacles,
             const CrowdParams& params)
    : layout_(layout), router_(router), obstacles_(obstacles), params_(params) {
  if (layout.pedestrians_paired) {
    for (const layout::Area& s : layout.pedestrian_starts) {
      int best = 0;
      for (int k = 1; k < static_cast<int>(layout.pedestrian_ends.size()); ++k) {
        if ((layout.pedestrian_ends[k].centre - s.centre).norm() < (layout.pedestrian_ends[best].centre - s.centre).norm()) {
          best = k;
        }
      }
      back_end_.push_back(best);
    }
  }
}

void Crowd::NewGoal(int i, Rng& rng) {
  if (layout_.pedestrian_circle.enabled) {
    // CrowdNav's goal: the start reflected through the centre (a pedestrian given up on crosses again).
    goal_[i] = 2.0 * layout_.pedestrian_circle.centre - pos_[i];
    held_for_[i] = 0;
    arrived_[i] = 0;
    return;
  }
  const auto& ends = layout_.pedestrian_ends;
  int end = 0;
  if (layout_.pedestrians_paired) {
    end = leg_[i] == 0 ? home_[i] : back_end_[home_[i]];
    leg_[i] ^= 1;
  } else {
    std::vector<int> choices;
    for (int k = 0; k < static_cast<int>(ends.size()); ++k) {
      if ((pos_[i] - ends[k].centre).norm() > ends[k].radius + 0.5) choices.push_back(k);
    }
    end = choices.empty() ? static_cast<int>(rng.Index(ends.size())) : choices[rng.Index(choices.size())];
  }
  Vec2 g;
  if (!layout::SampleInArea(layout_, ends[end], params_.radius + 0.05, rng, &g)) g = ends[end].centre;
  end_[i] = end;
  goal_[i] = g;
  carrot_age_[i] = kCarrotRefresh;  // refresh at the next step
  stalled_[i] = 0;
  held_for_[i] = 0;
  best_[i] = router_.Distance(pos_[i], end);
}

void Crowd::ResetState(size_t m) {
  vel_.assign(m, Vec2::Zero());
  goal_.assign(m, Vec2::Zero());
  carrot_.assign(m, Vec2::Zero());
  end_.assign(m, 0);
  carrot_age_.assign(m, 0);
  stalled_.assign(m, 0);
  best_.assign(m, 0.0);
  arrivals_.assign(m, 0);
  held_.assign(m, 0);
  held_for_.assign(m, 0);
  held_steps_total_ = 0;
  home_.assign(m, 0);
  leg_.assign(m, 0);
  arrived_.assign(m, 0);
}

Status Crowd::SpawnOnCircle(int n, const Vec2& robot_start, double gap, const Vec2* robot_goal, Rng& rng) {
  const layout::CircleCrossing& c = layout_.pedestrian_circle;
  const double r = params_.radius;
  const double apart = 2 * r + c.discomfort;  // CrowdNav: radius + other radius + discomfort_dist
  for (int i = 0; i < n; ++i) {
    bool placed = false;
    for (int k = 0; k < 10 * kSpawnAttempts && !placed; ++k) {
      const double angle = rng.Uniform(0.0, 2.0 * M_PI);
      const double nx = rng.Uniform(-c.noise, c.noise), ny = rng.Uniform(-c.noise, c.noise);
      const Vec2 p = c.centre + c.radius * Vec2(std::cos(angle), std::sin(angle)) + Vec2(nx, ny);
      const Vec2 g = 2.0 * c.centre - p;
      bool free = (p - robot_start).norm() >= gap && (g - robot_start).norm() >= gap;
      if (robot_goal) free = free && (p - *robot_goal).norm() >= gap && (g - *robot_goal).norm() >= gap;
      for (size_t j = 0; j < pos_.size() && free; ++j) {
        free = (p - pos_[j]).norm() >= apart && (p - goal_[j]).norm() >= apart;
      }
      if (!free || layout_.Clearance(p) < r || layout_.Clearance(g) < r) continue;
      pos_.push_back(p);
      NewGoal(i, rng);
      placed = true;
    }
    if (!placed) {
      return Status::Error("pedestrians: " + std::to_string(n) + " pedestrians do not fit on " + layout_.name +
                           "'s crossing circle (placed " + std::to_string(i) + ")");
    }
  }
  return Status::Ok();
}

Status Crowd::Spawn(int n, const Vec2& keep_clear, double gap, Rng& rng, const Vec2* robot_goal) {
  pos_.clear();
  ResetState(static_cast<size_t>(n));
  if (layout_.pedestrian_circle.enabled) return SpawnOnCircle(n, keep_clear, gap, robot_goal, rng);
  if (n > 0 && (layout_.pedestrian_starts.empty() || layout_.pedestrian_ends.empty())) {
    return Status::Error(layout_.name + ": has no pedestrian start or end areas");
  }
  const double r = params_.radius;
  for (int i = 0; i < n; ++i) {
    bool placed = false;
    for (int k = 0; k < kSpawnAttempts && !placed; ++k) {
      const int start = static_cast<int>(rng.Index(layout_.pedestrian_starts.size()));
      const layout::Area& area = layout_.pedestrian_starts[start];
      Vec2 p;
      if (!layout::SampleInArea(layout_, area, r + 0.05, rng, &p)) continue;
      if ((p - keep_clear).norm() < gap) continue;
      bool free = true;
      for (const Vec2& q : pos_) free = free && (p - q).norm() >= 2 * r + 0.1;
      if (!free) continue;
      pos_.push_back(p);
      home_[i] = start;
      placed = true;
    }
    if (!placed) {
      return Status::Error("pedestrians: " + std::to_string(n) + " pedestrians do not fit in " + layout_.name +
                           "'s start areas (placed " + std::to_string(i) + ")");
    }
    NewGoal(i, rng);
  }
  return Status::Ok();
}

void Crowd::Place(const std::vector<Vec2>& positions, Rng& rng) {
  const size_t m = positions.size();
  pos_ = positions;
  ResetState(m);
  for (size_t i = 0; i < m; ++i) {
    // Paired layouts: the start area nearest the given position is the pedestrian's own.
    const auto& starts = layout_.pedestrian_starts;
    for (int k = 1; k < static_cast<int>(starts.size()); ++k) {
      if ((starts[k].centre - pos_[i]).norm() < (starts[home_[i]].centre - pos_[i]).norm()) home_[i] = k;
    }
    NewGoal(static_cast<int>(i), rng);
  }
}

void Crowd::ComputeVelocities(const OrcaAgent* robot, double dt, Rng& rng, Vec2* robot_velocity) {
  const int n = size();
  const int patience_steps = static_cast<int>(std::ceil(params_.patience / dt));
  agents_.resize(n + (robot ? 1 : 0));
  const bool circle = layout_.pedestrian_circle.enabled;
  for (int i = 0; i < n; ++i) {
    Vec2 to;
    double d, speed;
    if (circle) {
      // CrowdNav's humans: straight at the goal, at pref_speed until its last metre, then at the remaining
      // distance per second, so they come to rest on it; no new goal, no patience.
      to = goal_[i] - pos_[i];
      d = to.norm();
      if (d < params_.goal_tolerance && !arrived_[i]) {
        arrived_[i] = 1;
        ++goals_reached_;
        ++arrivals_[i];
      }
      speed = std::min(params_.pref_speed, d);
    } else {
      if ((pos_[i] - goal_[i]).norm() < params_.goal_tolerance) {
        ++goals_reached_;
        ++arrivals_[i];
        NewGoal(i, rng);
      } else {
        const double d = router_.Distance(pos_[i], end_[i]);
        if (d < best_[i] - kProgress) {
          best_[i] = d;
          stalled_[i] = 0;
        } else if (++stalled_[i] > patience_steps) {
          ++goals_abandoned_;
          NewGoal(i, rng);
        }
      }
      if (++carrot_age_[i] >= kCarrotRefresh || (carrot_[i] - pos_[i]).norm() < 0.6) {
        carrot_[i] = router_.Carrot(pos_[i], end_[i], goal_[i]);
        carrot_age_[i] = 0;
      }
      to = carrot_[i] - pos_[i];
      d = to.norm();
      // Slow down on the last stretch so as not to overshoot the goal within a step.
      speed = carrot_[i] == goal_[i] ? std::min(params_.pref_speed, d / dt) : params_.pref_speed;
    }
    OrcaAgent& a = agents_[i];
    a.position = pos_[i];
    a.velocity = vel_[i];
    a.pref_velocity = d > 1e-9 ? Vec2(to * (speed / d)) : Vec2::Zero();
    a.radius = params_.radius;
    a.max_speed = params_.max_speed;
    a.steered = true;
  }
  if (robot) agents_[n] = *robot;
  OrcaParams orca = params_.orca;
  orca.max_neighbors = MaxNeighborsFor(orca.max_neighbors, n);
  ComputeOrcaVelocities(agents_, obstacles_, orca, dt, &new_vel_);
  for (int i = 0; i < n; ++i) vel_[i] = new_vel_[i];
  if (robot && robot_velocity) *robot_velocity = new_vel_[n];

  // No backing off: a pedestrian that ORCA sends away from where it wants to go stays put, and holds the
  // pedestrians near it too.
  std::fill(held_.begin(), held_.end(), 0);
  if (params_.backoff_angle < M_PI) {
    const double cos_limit = std::cos(params_.backoff_angle);
    const double stop_sq = params_.stop_radius * params_.stop_radius;
    for (int i = 0; i < n; ++i) {
      const Vec2& want = agents_[i].pref_velocity;
      const double speeds = want.norm() * vel_[i].norm();
      if (!(speeds > 1e-12) || vel_[i].dot(want) >= cos_limit * speeds) continue;
      held_[i] = 1;
      for (int j = 0; j < n; ++j) {
        if ((pos_[j] - pos_[i]).squaredNorm() <= stop_sq) held_[j] = 1;
      }
    }
  }
  for (int i = 0; i < n; ++i) {
    if (!held_[i]) {
      held_for_[i] = 0;
      continue;
    }
    vel_[i] = Vec2::Zero();  // it stands: its neighbours see it standing
    ++held_steps_total_;
    if (++held_for_[i] >= params_.stop_patience) {
      ++goals_abandoned_;
      NewGoal(i, rng);
    }
  }
}

void Crowd::Advance(double h) {
  for (int i = 0; i < size(); ++i) {
    if (!held_[i]) pos_[i] += vel_[i] * h;
  }
}

}  // namespace socnav::ped
