// CriticState: what the learner's critics may see of an episode beyond the robot's own observation
// (sac.critic_pedestrians, core/rl/sac.h). The actor, and so every deployed or evaluated policy, never sees it:
// it exists only in training, where the simulator knows the crowd exactly, and gives the value estimate the
// state that the lidar shows only in part (a pedestrian behind a jamb, its velocity, the robot's own motion).
//
// Layout, for k pedestrians (Dim(k) = 2 + 5 k floats), all in the robot frame (x ahead, y to the left):
//   [0]  robot linear velocity / v_max          [1]  robot angular velocity / w_max
//   then per pedestrian slot j < k, the pedestrians nearest the robot first (centre distance, index on ties):
//   [present (1), x / kPositionScale, y / kPositionScale, vx / kVelocityScale, vy / kVelocityScale]
//   with positions clipped to [-kMaxPosition, kMaxPosition] and velocities the pedestrian's own (world
//   velocity rotated into the robot frame); slots beyond the episode's pedestrians are all zero.
#pragma once

namespace socnav::env {

class NavEnv;

struct CriticState {
  static constexpr double kPositionScale = 5.0;  // m
  static constexpr double kMaxPosition = 2.0;    // observation units (10 m)
  static constexpr double kVelocityScale = 2.0;  // m/s, the paper pedestrians' speed

  static int Dim(int pedestrians) { return pedestrians > 0 ? 2 + 5 * pedestrians : 0; }
  // Writes Dim(pedestrians) floats for env's current state; nothing for pedestrians <= 0.
  static void Write(const NavEnv& env, int pedestrians, float* out);
  // Reflects a state in the robot's heading axis, in place (as MirrorAgentObservation does the observation):
  // the angular velocity and every pedestrian's y and vy change sign. Distances, and so the slots' order, stay.
  static void Mirror(float* state, int pedestrians);
};

}  // namespace socnav::env
