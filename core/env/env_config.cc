#include <cmath>
#include <sstream>

#include "core/base/json_util.h"
#include "core/env/env.h"

namespace socnav::env {

namespace ju = json_util;
using Json = nlohmann::json;

const char* OutcomeName(Outcome o) {
  switch (o) {
    case Outcome::kNone: return "none";
    case Outcome::kSuccess: return "success";
    case Outcome::kPedestrianCollision: return "pedestrian_collision";
    case Outcome::kObstacleCollision: return "obstacle_collision";
    case Outcome::kTimeout: return "timeout";
  }
  return "unknown";
}

void ObservationBounds(std::array<float, kObsDim>* lo, std::array<float, kObsDim>* hi) {
  lo->fill(0.0f);
  hi->fill(1.0f);
  (*hi)[0] = static_cast<float>(kMaxGoalDistanceObs);
  (*lo)[1] = (*lo)[2] = -1.0f;
  for (int i = kWaypointOffset; i < kObsDim; ++i) {
    (*lo)[i] = -static_cast<float>(kMaxWaypointObs);
    (*hi)[i] = static_cast<float>(kMaxWaypointObs);
  }
}

Status ApplyPedestrianProfile(const std::string& profile, PedestrianConfig* p) {
  if (profile == "paper") {
    *p = PedestrianConfig();  // the defaults are the paper's
    return Status::Ok();
  }
  if (profile == "courteous") {
    PedestrianConfig c;
    c.profile = "courteous";
    c.neighbor_dist = 10.0;   // CrowdNav's
    c.max_neighbors = 10;     // CrowdNav's
    c.time_horizon = 5.0;     // CrowdNav's
    c.time_horizon_obst = 2.0;
    c.goal_tolerance = 0.5;
    c.keep_right = 0.01;
    c.robot_agent = "unsteered";
    c.robot_margin = 0.15;
    c.robot_responsibility = 1.0;
    c.robot_hard = true;
    c.backoff_angle = M_PI;  // pedestrians may back off
    c.collision = "contact";
    *p = c;
    return Status::Ok();
  }
  if (profile == "crowdnav") {
    // The humans of CrowdNav's circle crossing (vita-epfl/CrowdNav, crowd_nav/configs/env.config and its
    // ORCA policy): the domain the paper runs its T1 in for the comparison with SARL.
    PedestrianConfig c;
    c.profile = "crowdnav";
    c.radius = 0.3;             // humans.radius
    c.pref_speed = 1.0;         // humans.v_pref
    c.max_speed = 1.0;
    c.neighbor_dist = 10.0;     // ORCA policy: neighbor_dist, max_neighbors, time_horizon, time_horizon_obst
    c.max_neighbors = 10;
    c.time_horizon = 5.0;
    c.time_horizon_obst = 5.0;
    // The paper runs T1 there "for the case of cooperative ORCA pedestrians": the humans see the robot, as
    // CrowdNav's humans do with robot.visible = true, as an agent moving at its real velocity that takes
    // half of each avoidance (plain reciprocal ORCA), with CrowdNav's 0.01 m added to the radius.
    // CrowdNav's own default, robot.visible = false, is robot_visible false over this profile.
    c.robot_agent = "unsteered";
    c.robot_responsibility = 0.5;
    c.robot_hard = false;
    c.robot_margin = 0.01;
    c.backoff_angle = M_PI;     // no stop rule: plain ORCA
    c.collision = "contact";    // a collision is robot and human discs touching
    *p = c;
    return Status::Ok();
  }
  return Status::Error("pedestrians.profile: '" + profile + "' is not one of paper, courteous, crowdnav");
}

Status EnvConfig::Validate() const {
  auto bad = [](const char* field, double v, const char* rule) {
    std::ostringstream os;
    os << field << ": " << v << " " << rule;
    return Status::Error(os.str());
  };
  if (!(robot.radius > 0 && robot.radius < 2)) return bad("robot.radius", robot.radius, "must be in (0, 2) m");
  if (!(robot.v_max > robot.v_min)) return bad("robot.v_max", robot.v_max, "must exceed robot.v_min");
  if (!(robot.w_max > 0)) return bad("robot.w_max", robot.w_max, "must be positive");
  if (!(robot.accel_v > 0)) return bad("robot.accel_v", robot.accel_v, "must be positive");
  if (!(robot.accel_w > 0)) return bad("robot.accel_w", robot.accel_w, "must be positive");
  if (robot.substeps < 1 || robot.substeps > 100) return bad("robot.substeps", robot.substeps, "must be in [1, 100]");
  if (!(pedestrians.radius > 0 && pedestrians.radius < 2)) return bad("pedestrians.radius", pedestrians.radius, "must be in (0, 2) m");
  if (!(pedestrians.max_speed >= pedestrians.pref_speed && pedestrians.pref_speed >= 0))
    return bad("pedestrians.max_speed", pedestrians.max_speed, "must be >= pref_speed >= 0");
  if (!(pedestrians.personal_space >= 0)) return bad("pedestrians.personal_space", pedestrians.personal_space, "must be >= 0");
  if (pedestrians.profile != "paper" && pedestrians.profile != "courteous" && pedestrians.profile != "crowdnav")
    return Status::Error("pedestrians.profile: '" + pedestrians.profile + "' is not one of paper, courteous, crowdnav");
  if (!(pedestrians.neighbor_dist > 0)) return bad("pedestrians.neighbor_dist", pedestrians.neighbor_dist, "must be positive");
  if (pedestrians.max_neighbors < 0) return bad("pedestrians.max_neighbors", pedestrians.max_neighbors, "must be >= 0 (0: the number of pedestrians)");
  if (!(pedestrians.time_horizon > 0)) return bad("pedestrians.time_horizon", pedestrians.time_horizon, "must be positive");
  if (!(pedestrians.time_horizon_obst > 0)) return bad("pedestrians.time_horizon_obst", pedestrians.time_horizon_obst, "must be positive");
  if (!(pedestrians.robot_responsibility >= 0.5 && pedestrians.robot_responsibility <= 1.0))
    return bad("pedestrians.robot_responsibility", pedestrians.robot_responsibility, "must be in [0.5, 1]");
  if (!(pedestrians.robot_margin >= 0 && pedestrians.robot_margin <= 1))
    return bad("pedestrians.robot_margin", pedestrians.robot_margin, "must be in [0, 1] m");
  if (!(pedestrians.patience > 0)) return bad("pedestrians.patience", pedestrians.patience, "must be positive");
  if (!(pedestrians.keep_right >= 0 && pedestrians.keep_right <= 0.2))
    return bad("pedestrians.keep_right", pedestrians.keep_right, "must be in [0, 0.2] rad");
  if (pedestrians.robot_agent != "participant" && pedestrians.robot_agent != "unsteered")
    return Status::Error("pedestrians.robot_agent: '" + pedestrians.robot_agent + "' is not one of participant, unsteered");
  if (!(pedestrians.backoff_angle > 0 && pedestrians.backoff_angle <= M_PI))
    return bad("pedestrians.backoff_angle", pedestrians.backoff_angle, "must be in (0, pi] rad");
  if (!(pedestrians.stop_radius >= 0 && pedestrians.stop_radius <= 20))
    return bad("pedestrians.stop_radius", pedestrians.stop_radius, "must be in [0, 20] m");
  if (pedestrians.stop_patience < 1) return bad("pedestrians.stop_patience", pedestrians.stop_patience, "must be >= 1");
  if (pedestrians.collision != "centre" && pedestrians.collision != "contact")
    return Status::Error("pedestrians.collision: '" + pedestrians.collision + "' is not one of centre, contact");
  if (!(pedestrians.collision_distance > 0 && pedestrians.collision_distance < 2))
    return bad("pedestrians.collision_distance", pedestrians.collision_distance, "must be in (0, 2) m");
  if (!(pedestrians.goal_tolerance > 0)) return bad("pedestrians.goal_tolerance", pedestrians.goal_tolerance, "must be positive");
  if (lidar.beams != kLidarBeams) return bad("lidar.beams", lidar.beams, "must be 128 (the observation layout)");
  if (!(lidar.fov > 0 && lidar.fov <= 2 * M_PI)) return bad("lidar.fov", lidar.fov, "must be in (0, 2 pi] rad");
  if (!(lidar.range_max > 0)) return bad("lidar.range_max", lidar.range_max, "must be positive");
  if (!(dt > 0 && dt <= 2)) return bad("dt", dt, "must be in (0, 2] s");
  if (max_steps < 1) return bad("max_steps", max_steps, "must be >= 1");
  if (!(goal_tolerance > 0)) return bad("goal_tolerance", goal_tolerance, "must be positive");
  if (!(waypoint_spacing > 0.1)) return bad("waypoint_spacing", waypoint_spacing, "must exceed 0.1 m");
  if (!(waypoint_reached > 0)) return bad("waypoint_reached", waypoint_reached, "must be positive");
  if (physics_substeps < 1 || physics_substeps > robot.substeps)
    return bad("physics_substeps", physics_substeps, "must be in [1, robot.substeps]");
  if (robot.substeps % physics_substeps != 0) return bad("physics_substeps", physics_substeps, "must divide robot.substeps");
  if ((pedestrians_min < 0) != (pedestrians_max < 0)) return bad("pedestrians_max", pedestrians_max, "give both pedestrians_min and pedestrians_max, or neither");
  if (pedestrians_max < pedestrians_min) return bad("pedestrians_max", pedestrians_max, "must be >= pedestrians_min");
  if (planner != "ompl" && planner != "grid") return Status::Error("planner: '" + planner + "' is not one of ompl, grid");
  if (!(planner_clearance >= 0)) return bad("planner_clearance", planner_clearance, "must be >= 0");
  if (planner_narrow != "tight" && planner_narrow != "widened") {
    return Status::Error("planner_narrow: '" + planner_narrow + "' is not one of tight, widened");
  }
  if (waypoint_skip != "near" && waypoint_skip != "in_sight") {
    return Status::Error("waypoint_skip: '" + waypoint_skip + "' is not one of near, in_sight");
  }
  return Status::Ok();
}

namespace {

// Reads the numeric fields listed into the struct; unknown keys are errors.
struct Field {
  const char* key;
  double* d = nullptr;
  int* i = nullptr;
  bool* b = nullptr;
  std::string* s = nullptr;
};

Status ReadFields(const Json& j, const std::string& path, std::initializer_list<Field> fields) {
  if (!j.is_object()) return Status::Error(path + ": expected an object, got " + ju::TypeName(j));
  for (auto it = j.begin(); it != j.end(); ++it) {
    const Field* f = nullptr;
    for (const Field& c : fields) if (it.key() == c.key) f = &c;
    const std::string where = ju::Join(path, it.key());
    if (!f) {
      std::ostringstream os;
      os << where << ": unknown key (allowed:";
      for (const Field& c : fields) os << ' ' << c.key;
      os << ')';
      return Status::Error(os.str());
    }
    if (f->s) {
      if (!it->is_string()) return Status::Error(where + ": expected a string");
      *f->s = it->get<std::string>();
    } else if (f->b) {
      if (!it->is_boolean()) return Status::Error(where + ": expected true or false");
      *f->b = it->get<bool>();
    } else if (f->i) {
      if (!it->is_number_integer()) return Status::Error(where + ": expected an integer");
      *f->i = it->get<int>();
    } else {
      if (!it->is_number()) return Status::Error(where + ": expected a number");
      *f->d = it->get<double>();
    }
  }
  return Status::Ok();
}

}  // namespace

Result<EnvConfig> EnvConfig::FromJson(const Json& j, const EnvConfig& base) {
  EnvConfig c = base;
  if (!j.is_object()) return Status::Error("env: expected an object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    const std::string path = "env." + k;
    Status s;
    if (k == "robot") {
      s = ReadFields(*it, path, {{"radius", &c.robot.radius}, {"v_min", &c.robot.v_min}, {"v_max", &c.robot.v_max},
                                 {"w_max", &c.robot.w_max}, {"accel_v", &c.robot.accel_v}, {"accel_w", &c.robot.accel_w},
                                 {"substeps", nullptr, &c.robot.substeps}});
    } else if (k == "pedestrians") {
      auto& p = c.pedestrians;
      // A profile sets every pedestrian field first; the other keys of the object then override single ones.
      if (it->is_object() && it->contains("profile")) {
        const Json& prof = (*it)["profile"];
        if (!prof.is_string()) return Status::Error(path + ".profile: expected a string (paper or courteous)");
        if (Status ps = ApplyPedestrianProfile(prof.get<std::string>(), &p); !ps.ok()) return ps.Context("env");
      }
      s = ReadFields(*it, path, {{"profile", nullptr, nullptr, nullptr, &p.profile}, {"radius", &p.radius}, {"pref_speed", &p.pref_speed}, {"max_speed", &p.max_speed},
                                 {"personal_space", &p.personal_space}, {"neighbor_dist", &p.neighbor_dist},
                                 {"max_neighbors", nullptr, &p.max_neighbors}, {"time_horizon", &p.time_horizon},
                                 {"time_horizon_obst", &p.time_horizon_obst}, {"goal_tolerance", &p.goal_tolerance},
                                 {"patience", &p.patience},
                                 {"robot_visible", nullptr, nullptr, &p.robot_visible},
                                 {"robot_responsibility", &p.robot_responsibility},
                                 {"robot_margin", &p.robot_margin},
                                 {"robot_hard", nullptr, nullptr, &p.robot_hard},
                                 {"keep_right", &p.keep_right},
                                 {"robot_agent", nullptr, nullptr, nullptr, &p.robot_agent},
                                 {"backoff_angle", &p.backoff_angle}, {"stop_radius", &p.stop_radius},
                                 {"stop_patience", nullptr, &p.stop_patience},
                                 {"collision", nullptr, nullptr, nullptr, &p.collision},
                                 {"collision_distance", &p.collision_distance}});
    } else if (k == "lidar") {
      s = ReadFields(*it, path, {{"beams", nullptr, &c.lidar.beams}, {"fov", &c.lidar.fov}, {"range_max", &c.lidar.range_max}});
    } else if (k == "reward") {
      auto& r = c.reward;
      s = ReadFields(*it, path, {{"goal", &r.goal}, {"timestep", &r.timestep}, {"collision", &r.collision},
                                 {"potential", &r.potential}, {"waypoint", &r.waypoint}});
    } else if (k == "planner") {
      if (!it->is_string()) return Status::Error(path + ": expected a string");
      c.planner = it->get<std::string>();
    } else if (k == "planner_narrow") {
      if (!it->is_string()) return Status::Error(path + ": expected a string");
      c.planner_narrow = it->get<std::string>();
    } else if (k == "waypoint_skip") {
      if (!it->is_string()) return Status::Error(path + ": expected a string");
      c.waypoint_skip = it->get<std::string>();
    } else {
      Json one = Json::object();
      one[k] = *it;
      s = ReadFields(one, "env", {{"dt", &c.dt}, {"max_steps", nullptr, &c.max_steps}, {"goal_tolerance", &c.goal_tolerance},
                                  {"waypoint_spacing", &c.waypoint_spacing}, {"waypoint_reached", &c.waypoint_reached},
                                  {"physics_substeps", nullptr, &c.physics_substeps},
                                  {"pedestrians_min", nullptr, &c.pedestrians_min},
                                  {"pedestrians_max", nullptr, &c.pedestrians_max},
                                  {"planner_clearance", &c.planner_clearance},
                                  {"record", nullptr, nullptr, &c.record}});
      if (!s.ok() && s.message().find("unknown key") != std::string::npos) {
        return Status::Error(path + ": unknown key (allowed: robot pedestrians lidar reward planner planner_narrow "
                             "waypoint_skip dt max_steps goal_tolerance waypoint_spacing waypoint_reached "
                             "physics_substeps pedestrians_min pedestrians_max planner_clearance record)");
      }
    }
    if (!s.ok()) return s;
  }
  if (Status s = c.Validate(); !s.ok()) return s.Context("env");
  return c;
}

Result<EnvConfig> EnvConfig::FromJson(const Json& j) { return FromJson(j, EnvConfig()); }

Json EnvConfig::ToJson() const {
  Json j = {{"robot", {{"radius", robot.radius}, {"v_min", robot.v_min}, {"v_max", robot.v_max}, {"w_max", robot.w_max},
                     {"accel_v", robot.accel_v}, {"accel_w", robot.accel_w}, {"substeps", robot.substeps}}},
          {"pedestrians", {{"profile", pedestrians.profile}, {"radius", pedestrians.radius}, {"pref_speed", pedestrians.pref_speed},
                           {"max_speed", pedestrians.max_speed}, {"personal_space", pedestrians.personal_space},
                           {"neighbor_dist", pedestrians.neighbor_dist}, {"max_neighbors", pedestrians.max_neighbors},
                           {"time_horizon", pedestrians.time_horizon}, {"time_horizon_obst", pedestrians.time_horizon_obst},
                           {"goal_tolerance", pedestrians.goal_tolerance}, {"patience", pedestrians.patience},
                           {"robot_visible", pedestrians.robot_visible},
                           {"robot_responsibility", pedestrians.robot_responsibility},
                           {"robot_margin", pedestrians.robot_margin},
                           {"robot_hard", pedestrians.robot_hard},
                           {"keep_right", pedestrians.keep_right},
                           {"robot_agent", pedestrians.robot_agent},
                           {"backoff_angle", pedestrians.backoff_angle},
                           {"stop_radius", pedestrians.stop_radius},
                           {"stop_patience", pedestrians.stop_patience},
                           {"collision", pedestrians.collision},
                           {"collision_distance", pedestrians.collision_distance}}},
          {"lidar", {{"beams", lidar.beams}, {"fov", lidar.fov}, {"range_max", lidar.range_max}}},
          {"reward", {{"goal", reward.goal}, {"timestep", reward.timestep}, {"collision", reward.collision},
                      {"potential", reward.potential}, {"waypoint", reward.waypoint}}},
          {"dt", dt}, {"max_steps", max_steps}, {"goal_tolerance", goal_tolerance},
          {"waypoint_spacing", waypoint_spacing}, {"waypoint_reached", waypoint_reached},
          {"physics_substeps", physics_substeps}, {"pedestrians_min", pedestrians_min},
          {"pedestrians_max", pedestrians_max}, {"planner", planner}, {"planner_clearance", planner_clearance},
          {"record", record}};
  // Written only when not the default, so that the configuration of every run before the option reads as it
  // did (stored specs, policy files).
  if (planner_narrow != "tight") j["planner_narrow"] = planner_narrow;
  if (waypoint_skip != "near") j["waypoint_skip"] = waypoint_skip;
  return j;
}

}  // namespace socnav::env
