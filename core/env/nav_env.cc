#include "core/env/nav_env.h"

#include <chrono>
#include <cmath>
#include <sstream>

#include "core/env/scene.h"
#include "core/ped/crowd.h"
#include "core/plan/planner.h"
#include "core/sim/sim.h"

namespace socnav::env {

using geom::Vec2;

namespace {

constexpr int kEpisodeAttempts = 50;      // start/goal pairs tried before Reset gives up
constexpr double kStartMargin = 0.1;      // m of clearance beyond the robot radius at start and goal
constexpr double kPedRobotSpawnGap = 1.5; // m between a spawned pedestrian and the robot's start
constexpr int kPreferredPlanIterations = 3000;  // the wide-clearance plan gives up early: the tight one follows
constexpr double kTightClearance = 0.05;  // m beyond the robot radius where the preferred clearance fails
constexpr double kPassedWaypoint = 1.5;   // m: a waypoint the robot is level with and this near is passed
constexpr double kSightClearance = 1e-3;  // m: a line of sight passes only cells with clearance (none occupied)

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

Vec2 ToRobotFrame(const Vec2& p, const Vec2& origin, double heading) {
  const Vec2 d = p - origin;
  const double c = std::cos(heading), s = std::sin(heading);
  return Vec2(c * d.x() + s * d.y(), -s * d.x() + c * d.y());
}

}  // namespace

ped::CrowdParams CrowdParamsOf(const EnvConfig& c) {
  const PedestrianConfig& p = c.pedestrians;
  ped::CrowdParams cp;
  cp.radius = p.radius;
  cp.pref_speed = p.pref_speed;
  cp.max_speed = p.max_speed;
  cp.goal_tolerance = p.goal_tolerance;
  cp.patience = p.patience;
  cp.orca.neighbor_dist = p.neighbor_dist;
  cp.orca.max_neighbors = p.max_neighbors;
  cp.orca.time_horizon = p.time_horizon;
  cp.orca.time_horizon_obst = p.time_horizon_obst;
  cp.orca.unsteered_responsibility = p.robot_responsibility;
  cp.orca.unsteered_hard = p.robot_hard;
  cp.orca.keep_right = p.keep_right;
  cp.backoff_angle = p.backoff_angle;
  cp.stop_radius = p.stop_radius;
  cp.stop_patience = p.stop_patience;
  return cp;
}

ped::OrcaAgent ParticipantRobotAgent(const EnvConfig& config, const Vec2& position, const Vec2& velocity) {
  ped::OrcaAgent r;
  r.position = position;
  r.radius = config.robot.radius + config.pedestrians.robot_margin;
  r.velocity = velocity;
  r.pref_velocity = Vec2::Zero();
  r.max_speed = config.pedestrians.max_speed;
  r.steered = true;
  return r;
}

double PsoOverlap(const Vec2& robot, double robot_radius, const std::vector<Vec2>& pedestrians,
                  double pedestrian_radius, double personal_space) {
  double sum = 0.0;
  for (const Vec2& p : pedestrians) {
    sum += std::max(0.0, robot_radius + pedestrian_radius + personal_space - (robot - p).norm());
  }
  return sum;
}

Result<std::shared_ptr<const Scene>> BuildScene(std::shared_ptr<const layout::Layout> layout, const EnvConfig& config) {
  if (!layout) return Status::Error("BuildScene: no layout");
  if (Status s = config.Validate(); !s.ok()) return s;
  if (layout->robot_routes.empty()) return Status::Error(layout->name + ": no robot routes");
  auto scene = std::make_shared<Scene>(layout, config.pedestrians.radius + 0.05);
  // The obstacle range ORCA asks for: a pedestrian's, or the robot's as a participant agent (its radius as the
  // pedestrians see it).
  const auto& pc = config.pedestrians;
  scene->obstacles.PrepareRange(
      ped::ObstacleRange(pc.time_horizon_obst, pc.max_speed, std::max(pc.radius, config.robot.radius + pc.robot_margin)));
  return std::shared_ptr<const Scene>(std::move(scene));
}

const layout::Layout& SceneLayout(const Scene& scene) { return *scene.layout; }

struct NavEnv::Impl {
  Impl(std::shared_ptr<const Scene> s, const EnvConfig& c)
      : scene(std::move(s)),
        layout(*scene->layout),
        config(c),
        planner(plan::MakePlanner(c.planner, scene->layout, c.robot.radius + c.planner_clearance,
                                  kPreferredPlanIterations)),
        tight_planner(plan::MakePlanner(c.planner, scene->layout, c.robot.radius + kTightClearance)),
        lidar(layout, c.lidar.beams, c.lidar.fov, c.lidar.range_max),
        contacts(layout, c.robot.radius, c.pedestrians.radius, std::max(1, layout.max_pedestrians)),
        crowd(layout, scene->router, scene->obstacles, CrowdParamsOf(c)) {
    limits.v_min = c.robot.v_min;
    limits.v_max = c.robot.v_max;
    limits.w_max = c.robot.w_max;
    limits.accel_v = c.robot.accel_v;
    limits.accel_w = c.robot.accel_w;
    obs.assign(kObsDim, 0.0f);
    ranges.assign(c.lidar.beams, 0.0f);
  }

  std::shared_ptr<const Scene> scene;
  const layout::Layout& layout;
  EnvConfig config;
  std::unique_ptr<plan::GlobalPlanner> planner;        // keeps planner_clearance
  std::unique_ptr<plan::GlobalPlanner> tight_planner;  // where that is too wide (narrow doors)
  // SetResetPlanner's pair for another RRT-Connect implementation (made on demand); null: the default pair.
  std::unique_ptr<plan::GlobalPlanner> alt_planner, alt_tight_planner;
  plan::RrtPath alt_path = plan::RrtPath::kOwn;
  sim::Lidar lidar;
  sim::ContactWorld contacts;
  sim::DiffDriveLimits limits;
  ped::Crowd crowd;

  Rng rng;
  uint64_t seed = 0;
  sim::DiffDriveState robot;
  Vec2 robot_orca_velocity = Vec2::Zero();  // robot_agent "participant": ORCA's own velocity for the robot
  // The profile's string choices, read once: the step tests these flags, not the strings.
  const bool centre_collision = config.pedestrians.collision == "centre";
  const bool robot_participates = config.pedestrians.robot_agent == "participant";
  const bool widen_narrow = config.planner_narrow == "widened";
  const bool skip_in_sight = config.waypoint_skip == "in_sight";
  Vec2 goal = Vec2::Zero();
  std::vector<Vec2> path;
  int next_wp = 0;
  double wp_dist = 0.0;  // distance to path[next_wp] after the last step


  std::vector<float> obs, ranges;
  EpisodeMetrics metrics;
  double pso_sum = 0.0;
  bool done = true;
  nlohmann::json frames = nlohmann::json::array();
  bool profiling = false;
  Profile profile;

  Status Reset(uint64_t episode_seed, int pedestrians);
  StepResult Step(const Action& a);
  void ComputePedestrianVelocities();
  sim::Contact Touching();
  void Observe();
  void Record(double reward);
};

Status NavEnv::Impl::Reset(uint64_t episode_seed, int pedestrians) {
  seed = episode_seed;
  rng.Seed(episode_seed);
  // Robot start, goal and global path.
  bool planned = false;
  plan::PlanError last_error = plan::PlanError::kNone;
  for (int attempt = 0; attempt < kEpisodeAttempts && !planned; ++attempt) {
    const layout::Route& route = layout.robot_routes[rng.Index(layout.robot_routes.size())];
    const bool swap = layout.routes_reversible && rng.Uniform() < 0.5;
    const layout::Area& from = swap ? route.goal : route.start;
    const layout::Area& to = swap ? route.start : route.goal;
    Vec2 s, g;
    const double c = config.robot.radius + kStartMargin;
    if (!layout::SampleInArea(layout, from, c, rng, &s) || !layout::SampleInArea(layout, to, c, rng, &g)) {
      last_error = plan::PlanError::kStartOccupied;
      continue;
    }
    const uint64_t plan_seed = rng.Next();
    plan::GlobalPlanner& main_planner = alt_planner ? *alt_planner : *planner;
    plan::PlanResult r = main_planner.Plan(s, g, plan_seed);
    // The preferred plan fails at a door narrower than its clearance, or gives up within its budget at one
    // barely wider (WALLS-B/G/H's 1.2 m doors), or at a start close to a wall.
    if (!r.ok() && config.planner_clearance > kTightClearance) {
      r = (alt_planner ? *alt_tight_planner : *tight_planner).Plan(s, g, plan_seed);
      if (r.ok() && widen_narrow) {
        r.path = plan::WidenPath(layout.grid, r.path, config.robot.radius + kTightClearance,
                                 config.robot.radius + config.planner_clearance);
      }
    }
    if (!r.ok()) {
      last_error = r.error;
      continue;
    }
    robot = sim::DiffDriveState();
    robot.position = s;
    robot.heading = rng.Uniform(-M_PI, M_PI);
    goal = g;
    path = geom::ResamplePolyline(r.path, config.waypoint_spacing);
    planned = true;
  }
  if (!planned) {
    return Status::Error(layout.name + ": could not sample a robot start and goal with a path (" +
                         plan::PlanErrorName(last_error) + " after " + std::to_string(kEpisodeAttempts) + " tries)");
  }
  next_wp = path.size() > 1 ? 1 : 0;
  wp_dist = (path[next_wp] - robot.position).norm();

  // Pedestrians.
  int n = pedestrians;
  if (n < 0) {
    const int hi = config.pedestrians_up_to_layout ? std::min(config.pedestrians_max, layout.max_pedestrians)
                                                   : config.pedestrians_max;
    n = config.pedestrians_min >= 0 ? config.pedestrians_min + static_cast<int>(rng.Index(hi - config.pedestrians_min + 1))
                                    : layout.default_pedestrians;
  }
  if (n > layout.max_pedestrians) {
    return Status::Error("pedestrians: " + std::to_string(n) + " exceeds the " + std::to_string(layout.max_pedestrians) +
                         " that " + layout.name + " allows (pedestrians.max of its layout file)");
  }
  if (n > 0 && layout.pedestrian_starts.empty()) return Status::Error(layout.name + ": has no pedestrian areas");
  // Circle crossing keeps CrowdNav's spacing: pedestrian radius + robot radius + discomfort distance.
  const double spawn_gap = layout.pedestrian_circle.enabled
                               ? config.pedestrians.radius + config.robot.radius + layout.pedestrian_circle.discomfort
                               : kPedRobotSpawnGap;
  if (Status st = crowd.Spawn(n, robot.position, spawn_gap, rng, &goal); !st.ok()) return st;
  const auto& ped_pos = crowd.positions();
  const double pr = config.pedestrians.radius;

  metrics = EpisodeMetrics();
  pso_sum = 0.0;
  done = false;
  robot_orca_velocity = Vec2::Zero();
  frames = nlohmann::json::array();
  contacts.SetPoses(robot.position, robot.heading, ped_pos.data(), centre_collision ? 0 : n);
  lidar.Scan(robot.position, robot.heading, ped_pos.data(), n, pr, ranges.data());
  Observe();
  if (config.record) Record(0.0);
  return Status::Ok();
}

void NavEnv::Impl::ComputePedestrianVelocities() {
  const auto& pc = config.pedestrians;
  if (!pc.robot_visible) {
    crowd.ComputeVelocities(nullptr, config.dt, rng);
    return;
  }
  // Participant: only its position follows the real robot. Otherwise the same agent, unsteered, moving as the
  // robot does.
  ped::OrcaAgent r = ParticipantRobotAgent(config, robot.position, robot_orca_velocity);
  if (robot_participates) {
    crowd.ComputeVelocities(&r, config.dt, rng, &robot_orca_velocity);
  } else {
    r.velocity = robot.v * Vec2(std::cos(robot.heading), std::sin(robot.heading));
    r.pref_velocity = r.velocity;
    r.max_speed = std::max(std::abs(config.robot.v_max), std::abs(config.robot.v_min));
    r.steered = false;
    crowd.ComputeVelocities(&r, config.dt, rng);
  }
}

// The robot's contact for the current poses: with collision "centre" a pedestrian counts when the centres
// are within collision_distance (Box2D then sees the walls only); a pedestrian wins over an obstacle.
sim::Contact NavEnv::Impl::Touching() {
  const int n = crowd.size();
  contacts.SetPoses(robot.position, robot.heading, crowd.positions().data(), centre_collision ? 0 : n);
  const sim::Contact contact = contacts.Update();
  if (!centre_collision || contact == sim::Contact::kPedestrian) return contact;
  const double limit_sq = config.pedestrians.collision_distance * config.pedestrians.collision_distance;
  for (const Vec2& p : crowd.positions()) {
    if ((p - robot.position).squaredNorm() < limit_sq) return sim::Contact::kPedestrian;
  }
  return contact;
}

void NavEnv::Impl::Observe() {
  const Vec2 g = ToRobotFrame(goal, robot.position, robot.heading);
  const double gd = g.norm();
  obs[kGoalOffset] = static_cast<float>(std::min(gd / kGoalDistanceScale, kMaxGoalDistanceObs));
  obs[kGoalOffset + 1] = gd > 1e-9 ? static_cast<float>(g.x() / gd) : 1.0f;
  obs[kGoalOffset + 2] = gd > 1e-9 ? static_cast<float>(g.y() / gd) : 0.0f;
  const float inv_range = static_cast<float>(1.0 / config.lidar.range_max);
  for (int i = 0; i < kLidarBeams; ++i) obs[kLidarOffset + i] = std::clamp(ranges[i] * inv_range, 0.0f, 1.0f);
  const int last = static_cast<int>(path.size()) - 1;
  for (int k = 0; k < kNumWaypoints; ++k) {
    const Vec2 w = ToRobotFrame(path[std::min(next_wp + k, last)], robot.position, robot.heading) / kWaypointScale;
    obs[kWaypointOffset + 2 * k] = static_cast<float>(std::clamp(w.x(), -kMaxWaypointObs, kMaxWaypointObs));
    obs[kWaypointOffset + 2 * k + 1] = static_cast<float>(std::clamp(w.y(), -kMaxWaypointObs, kMaxWaypointObs));
  }
}

void NavEnv::Impl::Record(double reward) {
  nlohmann::json peds = nlohmann::json::array();
  for (const Vec2& p : crowd.positions()) peds.push_back({p.x(), p.y()});
  nlohmann::json wps = nlohmann::json::array();
  const int last = static_cast<int>(path.size()) - 1;
  for (int k = 0; k < kNumWaypoints; ++k) {
    const Vec2& w = path[std::min(next_wp + k, last)];
    wps.push_back({w.x(), w.y()});
  }
  std::vector<double> lidar_m(ranges.begin(), ranges.end());
  for (double& r : lidar_m) r = std::round(r * 1000.0) / 1000.0;
  frames.push_back({{"t", metrics.steps * config.dt},
                    {"robot", {robot.position.x(), robot.position.y(), robot.heading}},
                    {"v", robot.v},
                    {"w", robot.w},
                    {"pedestrians", std::move(peds)},
                    {"lidar", std::move(lidar_m)},
                    {"waypoints", std::move(wps)},
                    {"reward", reward}});
}

StepResult NavEnv::Impl::Step(const Action& action) {
  assert(!done && "Step after the episode ended");
  StepResult result;
  const auto t0 = profiling ? Clock::now() : Clock::time_point();
  ComputePedestrianVelocities();
  const auto t1 = profiling ? Clock::now() : Clock::time_point();
  double t_robot = 0.0, t_physics = 0.0;

  // Robot and pedestrians move together in physics substeps; contacts are checked after each.
  const int k_phys = config.physics_substeps;
  const double h = config.dt / k_phys;
  const int robot_sub = config.robot.substeps / k_phys;
  sim::Contact contact = sim::Contact::kNone;
  for (int k = 0; k < k_phys && contact == sim::Contact::kNone; ++k) {
    const auto a = profiling ? Clock::now() : Clock::time_point();
    metrics.path_length += sim::StepDiffDrive(&robot, action.v, action.w, limits, h, robot_sub);
    crowd.Advance(h);
    const auto b = profiling ? Clock::now() : Clock::time_point();
    contact = Touching();
    if (profiling) {
      const auto c = Clock::now();
      t_robot += Seconds(a, b);
      t_physics += Seconds(b, c);
    }
  }
  const auto t2 = profiling ? Clock::now() : Clock::time_point();
  lidar.Scan(robot.position, robot.heading, crowd.positions().data(), crowd.size(), config.pedestrians.radius,
             ranges.data());
  const auto t3 = profiling ? Clock::now() : Clock::time_point();

  // Reward and termination.
  const RewardConfig& rw = config.reward;
  double reward = rw.timestep;
  metrics.steps += 1;
  metrics.time = metrics.steps * config.dt;
  pso_sum += 100.0 * PsoOverlap(robot.position, config.robot.radius, crowd.positions(), config.pedestrians.radius,
                                config.pedestrians.personal_space);
  if (contact != sim::Contact::kNone) {
    reward += rw.collision;
    result.terminated = true;
    result.outcome = contact == sim::Contact::kPedestrian ? Outcome::kPedestrianCollision : Outcome::kObstacleCollision;
  } else {
    const int last = static_cast<int>(path.size()) - 1;
    const double d_now = (path[next_wp] - robot.position).norm();
    reward += rw.potential * (wp_dist - d_now);
    wp_dist = d_now;
    // The window advances past a waypoint of the window reached within waypoint_reached (with the bonus,
    // skipping any the robot went round, e.g. while giving way), or, without bonus, past a waypoint of the
    // window the robot is near and level with along the path: a detour never leaves the window behind.
    // With waypoint_skip "in_sight", a skip needs the waypoint the window skips to (reached: that one; passed:
    // the next) in sight of the robot; the next waypoint itself reached is the paper's rule and always counts.
    auto in_sight = [&](int k) {
      return !skip_in_sight || plan::SegmentClear(layout.grid, robot.position, path[k], kSightClearance);
    };
    int reached = -1;
    for (int k = std::min(last - 1, next_wp + kNumWaypoints - 1); k >= next_wp; --k) {
      if ((path[k] - robot.position).norm() < config.waypoint_reached && (k == next_wp || in_sight(k))) {
        reached = k;
        break;
      }
    }
    if (reached >= 0) {
      next_wp = reached + 1;
      reward += rw.waypoint;
    } else {
      for (int k = std::min(last - 1, next_wp + kNumWaypoints - 1); k >= next_wp; --k) {
        const Vec2 rel = robot.position - path[k];
        if (rel.norm() < kPassedWaypoint && rel.dot(path[k + 1] - path[k]) > 0.0 && in_sight(k + 1)) {
          next_wp = k + 1;
          break;
        }
      }
    }
    wp_dist = (path[next_wp] - robot.position).norm();
    if ((goal - robot.position).norm() < config.goal_tolerance) {
      reward += rw.goal;
      result.terminated = true;
      result.outcome = Outcome::kSuccess;
    } else if (metrics.steps >= config.max_steps) {
      result.truncated = true;
      result.outcome = Outcome::kTimeout;
    }
  }
  result.reward = reward;
  metrics.episode_return += reward;
  metrics.pso_cm = pso_sum / metrics.steps;
  if (result.terminated || result.truncated) {
    done = true;
    metrics.outcome = result.outcome;
  }
  Observe();
  if (config.record) Record(reward);
  if (profiling) {
    const auto t4 = Clock::now();
    profile.pedestrians += Seconds(t0, t1);
    profile.robot += t_robot;
    profile.physics += t_physics;
    profile.lidar += Seconds(t2, t3);
    profile.rest += Seconds(t3, t4);
    profile.steps += 1;
  }
  return result;
}

NavEnv::NavEnv(std::shared_ptr<const Scene> scene, const EnvConfig& config)
    : impl_(std::make_unique<Impl>(std::move(scene), config)) {
  assert(config.Validate().ok());
}
NavEnv::~NavEnv() = default;

Status NavEnv::Reset(uint64_t seed, int pedestrians) { return impl_->Reset(seed, pedestrians); }
StepResult NavEnv::Step(const Action& action) { return impl_->Step(action); }
bool NavEnv::Done() const { return impl_->done; }
const float* NavEnv::Observation() const { return impl_->obs.data(); }
const EpisodeMetrics& NavEnv::Metrics() const { return impl_->metrics; }
Vec2 NavEnv::RobotPosition() const { return impl_->robot.position; }
double NavEnv::RobotHeading() const { return impl_->robot.heading; }
double NavEnv::RobotV() const { return impl_->robot.v; }
double NavEnv::RobotW() const { return impl_->robot.w; }
const std::vector<Vec2>& NavEnv::PedestrianPositions() const { return impl_->crowd.positions(); }
const std::vector<Vec2>& NavEnv::PedestrianVelocities() const { return impl_->crowd.velocities(); }
const std::vector<float>& NavEnv::LidarRanges() const { return impl_->ranges; }
Vec2 NavEnv::Goal() const { return impl_->goal; }
const std::vector<Vec2>& NavEnv::Path() const { return impl_->path; }
int NavEnv::NextWaypoint() const { return impl_->next_wp; }
const layout::Layout& NavEnv::Layout() const { return impl_->layout; }
const EnvConfig& NavEnv::Config() const { return impl_->config; }
uint64_t NavEnv::EpisodeSeed() const { return impl_->seed; }
const NavEnv::Profile& NavEnv::GetProfile() const { return impl_->profile; }
void NavEnv::EnableProfile(bool on) { impl_->profiling = on; }
void NavEnv::SetReferenceReset(bool on) { SetResetPlanner(on ? plan::RrtPath::kReference : plan::RrtPath::kOwn); }
void NavEnv::SetResetPlanner(plan::RrtPath path) {
  Impl& m = *impl_;
  if (path == plan::RrtPath::kOwn) {
    m.alt_planner.reset();
    m.alt_tight_planner.reset();
    return;
  }
  if (m.alt_planner && m.alt_path == path) return;
  m.alt_path = path;
  m.alt_planner = plan::MakePlanner(m.config.planner, m.scene->layout,
                                    m.config.robot.radius + m.config.planner_clearance, kPreferredPlanIterations, path);
  m.alt_tight_planner = plan::MakePlanner(m.config.planner, m.scene->layout, m.config.robot.radius + kTightClearance,
                                          20000, path);
}

void NavEnv::PlaceForTest(const Vec2& robot, double heading, const std::vector<Vec2>& pedestrians) {
  Impl& m = *impl_;
  m.robot.position = robot;
  m.robot.heading = heading;
  m.robot.v = m.robot.w = 0.0;
  m.crowd.Place(pedestrians, m.rng);
  m.wp_dist = (m.path[m.next_wp] - robot).norm();
  m.lidar.Scan(robot, heading, pedestrians.data(), static_cast<int>(pedestrians.size()), m.config.pedestrians.radius,
               m.ranges.data());
  m.Observe();
}

nlohmann::json NavEnv::Recording() const {
  const Impl& m = *impl_;
  nlohmann::json path = nlohmann::json::array();
  for (const Vec2& p : m.path) path.push_back({p.x(), p.y()});
  return {{"format", "socnav-episode/1"},
          {"layout", m.layout.name},
          {"seed", m.seed},
          {"dt", m.config.dt},
          {"robot_radius", m.config.robot.radius},
          {"pedestrian_radius", m.config.pedestrians.radius},
          {"personal_space", m.config.pedestrians.personal_space},
          {"lidar", {{"beams", m.config.lidar.beams}, {"fov", m.config.lidar.fov}, {"range", m.config.lidar.range_max}}},
          {"goal", {m.goal.x(), m.goal.y()}},
          {"path", std::move(path)},
          {"outcome", OutcomeName(m.metrics.outcome)},
          {"steps", m.metrics.steps},
          {"pso", m.metrics.pso_cm},
          {"path_length", m.metrics.path_length},
          {"return", m.metrics.episode_return},
          {"frames", m.frames}};
}

}  // namespace socnav::env
