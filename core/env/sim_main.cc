// socnav-sim: runs episodes of the environment with a scripted path-following policy and draws one.
//
//   socnav-sim [--layout NAME] [--episodes N] [--pedestrians N] [--seed S] [--out DIR]
//
// Writes DIR/episode-K.svg (the layout with the robot's and pedestrians' trajectories) and DIR/episode-K.json
// (the socnav-episode/1 recording) for every episode, and prints one line per episode. The scripted policy
// steers at the waypoint after the next and does not avoid pedestrians: it shows the task, not a solution.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/env/nav_env.h"
#include "core/layout/layout.h"
#include "core/layout/svg.h"

namespace {

socnav::env::Action FollowPath(const socnav::env::NavEnv& env) {
  const auto& path = env.Path();
  const auto target = path[std::min<size_t>(env.NextWaypoint() + 1, path.size() - 1)];
  const socnav::geom::Vec2 d = target - env.RobotPosition();  // evaluated now: RobotPosition() is a temporary
  const double err = socnav::geom::WrapAngle(std::atan2(d.y(), d.x()) - env.RobotHeading());
  return {std::abs(err) > 0.6 ? 0.0 : std::cos(err), std::clamp(1.5 * err, -0.5, 0.5)};
}

int Usage() {
  std::fprintf(stderr, "usage: socnav-sim [--layout NAME] [--episodes N] [--pedestrians N] [--seed S] [--out DIR]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace socnav;
  std::string layout_name = "WALLS-H", out = "out/sim";
  int episodes = 3, pedestrians = -1;
  uint64_t seed = 1;
  for (int i = 1; i < argc; ++i) {
    const bool has = i + 1 < argc;
    if (!std::strcmp(argv[i], "--layout") && has) layout_name = argv[++i];
    else if (!std::strcmp(argv[i], "--episodes") && has) episodes = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--pedestrians") && has) pedestrians = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--seed") && has) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (!std::strcmp(argv[i], "--out") && has) out = argv[++i];
    else return Usage();
  }
  if (episodes < 1 || episodes > 1000) return Usage();
  auto layout = layout::LoadNamed(layout_name);
  if (!layout.ok()) {
    std::fprintf(stderr, "socnav-sim: %s\n", layout.status().message().c_str());
    return 1;
  }
  env::EnvConfig config;
  config.record = true;
  auto scene = env::BuildScene(*layout, config);
  if (!scene.ok()) {
    std::fprintf(stderr, "socnav-sim: %s\n", scene.status().message().c_str());
    return 1;
  }
  std::filesystem::create_directories(out);
  env::NavEnv env(*scene, config);
  for (int k = 0; k < episodes; ++k) {
    if (Status s = env.Reset(DeriveSeed(seed, k), pedestrians); !s.ok()) {
      std::fprintf(stderr, "socnav-sim: %s\n", s.message().c_str());
      return 1;
    }
    layout::SvgOverlay overlay;
    overlay.planned_path = env.Path();
    overlay.episode_start = env.RobotPosition();
    overlay.episode_goal = env.Goal();
    overlay.pedestrian_trajectories.resize(env.PedestrianPositions().size());
    auto record = [&] {
      overlay.robot_trajectory.push_back(env.RobotPosition());
      for (size_t j = 0; j < env.PedestrianPositions().size(); ++j) {
        overlay.pedestrian_trajectories[j].push_back(env.PedestrianPositions()[j]);
      }
    };
    record();
    while (!env.Done()) {
      env.Step(FollowPath(env));
      record();
    }
    const auto& m = env.Metrics();
    overlay.robot_final = env.RobotPosition();
    overlay.robot_radius = config.robot.radius;
    overlay.pedestrians_final = env.PedestrianPositions();
    overlay.pedestrian_radius = config.pedestrians.radius;
    overlay.goal_tolerance = config.goal_tolerance;
    char caption[160];
    std::snprintf(caption, sizeof caption, "episode %d: %s after %d steps, path %.1f m, PSO %.2f cm", k,
                  env::OutcomeName(m.outcome), m.steps, m.path_length, m.pso_cm);
    overlay.caption = caption;
    const std::string base = out + "/episode-" + std::to_string(k);
    std::ofstream(base + ".svg") << layout::RenderLayoutSvg(**layout, &overlay);
    std::ofstream(base + ".json") << env.Recording().dump();
    std::printf("%s %s -> %s.svg\n", layout_name.c_str(), caption, base.c_str());
  }
  return 0;
}
