#include "core/env/critic_state.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "core/env/nav_env.h"

namespace socnav::env {

void CriticState::Write(const NavEnv& env, int pedestrians, float* out) {
  if (pedestrians <= 0) return;
  const RobotConfig& robot = env.Config().robot;
  out[0] = static_cast<float>(env.RobotV() / robot.v_max);
  out[1] = static_cast<float>(env.RobotW() / robot.w_max);
  std::fill(out + 2, out + Dim(pedestrians), 0.0f);

  const geom::Vec2 p = env.RobotPosition();
  const double c = std::cos(env.RobotHeading()), s = std::sin(env.RobotHeading());
  const std::vector<geom::Vec2>& pos = env.PedestrianPositions();
  const std::vector<geom::Vec2>& vel = env.PedestrianVelocities();
  const int n = static_cast<int>(pos.size());
  // The nearest `pedestrians` of them, by distance then index (a partial sort: a crowd is a few dozen).
  thread_local std::vector<int> order;
  order.resize(n);
  std::iota(order.begin(), order.end(), 0);
  const int take = std::min(n, pedestrians);
  std::partial_sort(order.begin(), order.begin() + take, order.end(), [&](int a, int b) {
    const double da = (pos[a] - p).squaredNorm(), db = (pos[b] - p).squaredNorm();
    return da != db ? da < db : a < b;
  });
  auto clip = [](double x) {
    return static_cast<float>(std::clamp(x, -kMaxPosition, kMaxPosition));
  };
  for (int j = 0; j < take; ++j) {
    const int i = order[j];
    const geom::Vec2 d = pos[i] - p;
    const geom::Vec2& v = vel[i];
    float* slot = out + 2 + 5 * j;
    slot[0] = 1.0f;
    slot[1] = clip((c * d.x() + s * d.y()) / kPositionScale);
    slot[2] = clip((-s * d.x() + c * d.y()) / kPositionScale);
    slot[3] = static_cast<float>((c * v.x() + s * v.y()) / kVelocityScale);
    slot[4] = static_cast<float>((-s * v.x() + c * v.y()) / kVelocityScale);
  }
}

void CriticState::Mirror(float* state, int pedestrians) {
  if (pedestrians <= 0) return;
  state[1] = -state[1];
  for (int j = 0; j < pedestrians; ++j) {
    float* slot = state + 2 + 5 * j;
    slot[2] = -slot[2];  // y
    slot[4] = -slot[4];  // vy
  }
}

}  // namespace socnav::env
