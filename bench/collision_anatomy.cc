// collision_anatomy: how pedestrian collisions happen, for one policy on one layout.
//
//   build/bench/collision_anatomy [--json] --policy PATH|still|BASELINE [--layout NAME] [--pedestrians N]
//                                 [--episodes N] [--seed S] [--env JSON]
//
// Runs the policy (a policy.json actor, a baseline by name such as ros-nav, or "still": a robot that never
// moves) on the evaluation protocol's
// episode seeds and, for each episode ending in a pedestrian collision, looks at the last step: the robot's
// speed, the pedestrian's speed, which of the two closed the gap (the components of their velocities along the
// line between them) and where the pedestrian was in the robot's frame (ahead, beside, behind: the lidar's
// 270 degree field of view leaves 90 degrees behind the robot unseen). With --json, every failed episode is
// listed (outcome, where the robot ended, its goal; for wall collisions and timeouts the distance to the
// nearest pedestrian and its bearing in the robot's frame), and the wall collisions with a pedestrian within
// 0.8 m are summed up: where it was (ahead, beside, behind), whether the robot was reversing, its speed.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/baselines/baselines.h"
#include "core/env/nav_env.h"
#include "core/eval/episode_seeds.h"
#include "core/eval/eval_job.h"
#include "core/eval/policy.h"
#include "core/layout/layout.h"

namespace {

int Usage() {
  std::fprintf(stderr, "usage: collision_anatomy [--json] --policy PATH|still|BASELINE [--layout NAME] "
                       "[--pedestrians N] [--episodes N] [--seed S] [--env JSON]\n");
  return 2;
}

// Where a pedestrian |deg| degrees off the robot's heading is: 0 ahead (within 45), 1 beside, 2 behind (beyond 135).
int Side(double deg) { return deg > 135 ? 2 : deg > 45 ? 1 : 0; }

}  // namespace

int main(int argc, char** argv) {
  using namespace socnav;
  using geom::Vec2;
  bool json = false;
  std::string policy_path, layout_name = "WALLS-B";
  int peds = -1, episodes = 300;
  uint64_t seed = 1;
  nlohmann::json env_overrides = nlohmann::json::object();
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--json")) json = true;
    else if (!std::strcmp(argv[i], "--policy") && i + 1 < argc) policy_path = argv[++i];
    else if (!std::strcmp(argv[i], "--layout") && i + 1 < argc) layout_name = argv[++i];
    else if (!std::strcmp(argv[i], "--pedestrians") && i + 1 < argc) peds = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--episodes") && i + 1 < argc) episodes = std::atoi(argv[++i]);
    else if (!std::strcmp(argv[i], "--seed") && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (!std::strcmp(argv[i], "--env") && i + 1 < argc) env_overrides = nlohmann::json::parse(argv[++i], nullptr, false);
    else return Usage();
  }
  if (policy_path.empty()) return Usage();
  const bool still = policy_path == "still";
  std::unique_ptr<eval::Policy> policy;
  baselines::RegisterAll();
  if (!still) {
    const std::vector<std::string> names = eval::RegisteredBaselines();
    const bool baseline = std::find(names.begin(), names.end(), policy_path) != names.end();
    auto p = eval::MakePolicy(baseline ? nlohmann::json{{"type", "baseline"}, {"name", policy_path}}
                                       : nlohmann::json{{"type", "sac"}, {"path", policy_path}},
                              "--policy");
    if (!p.ok()) return std::fprintf(stderr, "%s\n", p.status().message().c_str()), 1;
    policy = std::move(*p);
  }
  auto layout = layout::LoadNamed(layout_name);
  if (!layout.ok()) return std::fprintf(stderr, "%s\n", layout.status().message().c_str()), 1;
  if (peds < 0) peds = (*layout)->default_pedestrians;
  auto parsed = env::EnvConfig::FromJson(env_overrides);
  if (!parsed.ok()) return std::fprintf(stderr, "%s\n", parsed.status().message().c_str()), 1;
  const env::EnvConfig config = *parsed;
  auto scene = env::BuildScene(*layout, config);
  if (!scene.ok()) return std::fprintf(stderr, "%s\n", scene.status().message().c_str()), 1;
  env::NavEnv env(*scene, config);

  int outcomes[5] = {0, 0, 0, 0, 0};
  int pc = 0, robot_slow = 0, robot_closing_more = 0, behind = 0, beside = 0, ahead = 0, reversing = 0;
  double sum_v = 0, sum_ped_speed = 0, sum_robot_close = 0, sum_ped_close = 0;
  // Wall collisions, and those with a pedestrian within kMakingWay of the robot: where that pedestrian was.
  constexpr double kMakingWay = 0.8;  // m, centre to centre (they touch at 0.48 m)
  int wc = 0, wc_near = 0, wc_ahead = 0, wc_beside = 0, wc_behind = 0, wc_near_reversing = 0;
  double wc_near_v = 0;
  nlohmann::json cases = nlohmann::json::array();
  for (int k = 0; k < episodes; ++k) {
    if (Status s = eval::ResetProtocolEpisode(env, eval::EpisodeSeed(seed, layout_name, peds, 0, k), peds); !s.ok()) {
      return std::fprintf(stderr, "%s\n", s.message().c_str()), 1;
    }
    if (policy) policy->BeginEpisode(env);
    std::vector<Vec2> prev_pos;
    Vec2 prev_robot;
    env::StepResult r;
    while (!env.Done()) {
      prev_pos = env.PedestrianPositions();
      prev_robot = env.RobotPosition();
      env::Action act;
      if (policy) act = policy->Act(env);
      r = env.Step(act);
    }
    outcomes[static_cast<int>(r.outcome)]++;
    if (r.outcome == env::Outcome::kObstacleCollision || r.outcome == env::Outcome::kTimeout) {
      // How far the nearest pedestrian was (centre to centre) when it ended: a wall hit beside a pedestrian
      // is a robot making way.
      // and where it was in the robot's frame (degrees, 0 ahead, positive to the left, +-180 behind).
      double nearest = std::numeric_limits<double>::infinity(), bearing = 0.0;
      for (const Vec2& p : env.PedestrianPositions()) {
        const Vec2 d = p - env.RobotPosition();
        if (d.norm() < nearest) {
          nearest = d.norm();
          bearing = std::remainder(std::atan2(d.y(), d.x()) - env.RobotHeading(), 2 * M_PI) * 180.0 / M_PI;
        }
      }
      if (r.outcome == env::Outcome::kObstacleCollision) {
        ++wc;
        if (nearest < kMakingWay) {
          ++wc_near;
          wc_near_v += env.RobotV();
          if (env.RobotV() < -0.01) ++wc_near_reversing;
          int* side[] = {&wc_ahead, &wc_beside, &wc_behind};
          ++*side[Side(std::abs(bearing))];
        }
      }
      cases.push_back({{"episode", k}, {"outcome", env::OutcomeName(r.outcome)}, {"step", env.Metrics().steps},
                       {"robot", {env.RobotPosition().x(), env.RobotPosition().y()}}, {"robot_v", env.RobotV()},
                       {"goal", {env.Goal().x(), env.Goal().y()}},
                       {"nearest_pedestrian", std::isfinite(nearest) ? nlohmann::json(nearest) : nlohmann::json()},
                       {"nearest_pedestrian_bearing", std::isfinite(nearest) ? nlohmann::json(bearing) : nlohmann::json()}});
    }
    if (r.outcome != env::Outcome::kPedestrianCollision) continue;
    // The pedestrian nearest the robot at the end is the one hit.
    const auto& pos = env.PedestrianPositions();
    int j = 0;
    for (int i = 1; i < static_cast<int>(pos.size()); ++i) {
      if ((pos[i] - env.RobotPosition()).norm() < (pos[j] - env.RobotPosition()).norm()) j = i;
    }
    const double dt = config.dt;
    const Vec2 robot_vel = (env.RobotPosition() - prev_robot) / dt;
    const Vec2 ped_vel = (pos[j] - prev_pos[j]) / dt;
    const Vec2 line = pos[j] - prev_robot;  // robot -> pedestrian
    const Vec2 u = line.norm() > 1e-9 ? Vec2(line / line.norm()) : Vec2(1, 0);
    const double robot_close = robot_vel.dot(u);   // robot moving towards the pedestrian
    const double ped_close = -ped_vel.dot(u);      // pedestrian moving towards the robot
    const Vec2 rel = pos[j] - env.RobotPosition();
    const double bearing = std::remainder(std::atan2(rel.y(), rel.x()) - env.RobotHeading(), 2 * M_PI);
    const double deg = std::abs(bearing) * 180.0 / M_PI;
    ++pc;
    sum_v += env.RobotV();
    sum_ped_speed += ped_vel.norm();
    sum_robot_close += robot_close;
    sum_ped_close += ped_close;
    if (std::abs(env.RobotV()) < 0.1) ++robot_slow;
    if (env.RobotV() < -0.01) ++reversing;
    if (robot_close > ped_close) ++robot_closing_more;
    int* side[] = {&ahead, &beside, &behind};
    ++*side[Side(deg)];
    cases.push_back({{"episode", k}, {"outcome", env::OutcomeName(r.outcome)}, {"step", env.Metrics().steps}, {"robot", {env.RobotPosition().x(), env.RobotPosition().y()}},
                     {"robot_v", env.RobotV()}, {"ped_speed", ped_vel.norm()}, {"robot_closing", robot_close},
                     {"ped_closing", ped_close}, {"bearing_deg", bearing * 180.0 / M_PI}});
  }
  const double n = std::max(pc, 1);
  nlohmann::json out = {
      {"layout", layout_name}, {"pedestrians", peds}, {"episodes", episodes}, {"policy", policy_path},
      {"outcomes", {{"success", outcomes[1]}, {"pedestrian_collision", outcomes[2]},
                    {"obstacle_collision", outcomes[3]}, {"timeout", outcomes[4]}}},
      {"pedestrian_collisions",
       {{"robot_below_0_1_mps", robot_slow}, {"robot_reversing", reversing},
        {"robot_closed_more", robot_closing_more}, {"ahead", ahead}, {"beside", beside}, {"behind", behind},
        {"mean_robot_v", sum_v / n}, {"mean_ped_speed", sum_ped_speed / n},
        {"mean_robot_closing", sum_robot_close / n}, {"mean_ped_closing", sum_ped_close / n}}},
      {"wall_collisions",
       {{"total", wc}, {"pedestrian_within_0_8_m", wc_near}, {"ahead", wc_ahead}, {"beside", wc_beside},
        {"behind", wc_behind}, {"reversing", wc_near_reversing},
        {"mean_robot_v", wc_near > 0 ? nlohmann::json(wc_near_v / wc_near) : nlohmann::json()}}},
      {"cases", cases}};
  if (json) {
    std::printf("%s\n", out.dump(2).c_str());
  } else {
    std::printf("%s %d peds, %d episodes: success %d, pedestrian collisions %d, obstacle %d, timeout %d\n",
                layout_name.c_str(), peds, episodes, outcomes[1], outcomes[2], outcomes[3], outcomes[4]);
    std::printf("  of the pedestrian collisions: robot slower than 0.1 m/s %d, reversing %d, robot closed more %d; "
                "pedestrian ahead %d, beside %d, behind %d\n",
                robot_slow, reversing, robot_closing_more, ahead, beside, behind);
    std::printf("  mean robot v %.2f m/s, pedestrian speed %.2f m/s, closing: robot %.2f, pedestrian %.2f m/s\n",
                sum_v / n, sum_ped_speed / n, sum_robot_close / n, sum_ped_close / n);
    std::printf("  of the %d wall collisions, %d with a pedestrian within %.1f m: it was ahead %d, beside %d, behind %d; "
                "robot reversing %d, mean robot v %.2f m/s\n",
                wc, wc_near, kMakingWay, wc_ahead, wc_beside, wc_behind, wc_near_reversing,
                wc_near > 0 ? wc_near_v / wc_near : 0.0);
  }
  return 0;
}
