#include "core/layout/procedural.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <queue>
#include <sstream>

#include "core/base/json_util.h"
#include "core/base/rng.h"
#include "core/layout/layout_internal.h"

namespace socnav::layout {

namespace ju = json_util;
using Json = nlohmann::json;

// ---------------------------------------------------------------------------------------------- params

Result<ProcParams> ProcParams::FromJson(const Json& j) {
  ProcParams p;
  if (j.is_null()) return p;
  if (!j.is_object()) return Status::Error("procedural params: expected an object");
  if (Status s = ju::CheckKeys(j, "", {"world", "corridor_width_min", "corridor_width_max", "door_width_min",
                                       "door_width_max", "wall_thickness_min", "wall_thickness_max",
                                       "room_probability", "max_rooms", "hall_size_min", "hall_size_max",
                                       "pillars_min", "pillars_max", "clutter_min", "clutter_max", "obstacle_gap",
                                       "route_length_min", "route_length_max", "routes", "pedestrians",
                                       "max_pedestrians", "kinds"});
      !s.ok()) return s;
  if (Status s = ju::ReadNumberFields(
          j.contains("kinds") ? [&] { Json c = j; c.erase("kinds"); return c; }() : j, "",
          {{"world", &p.world},
           {"corridor_width_min", &p.corridor_width_min},
           {"corridor_width_max", &p.corridor_width_max},
           {"door_width_min", &p.door_width_min},
           {"door_width_max", &p.door_width_max},
           {"wall_thickness_min", &p.wall_thickness_min},
           {"wall_thickness_max", &p.wall_thickness_max},
           {"room_probability", &p.room_probability},
           {"max_rooms", nullptr, &p.max_rooms},
           {"hall_size_min", &p.hall_size_min},
           {"hall_size_max", &p.hall_size_max},
           {"pillars_min", nullptr, &p.pillars_min},
           {"pillars_max", nullptr, &p.pillars_max},
           {"clutter_min", nullptr, &p.clutter_min},
           {"clutter_max", nullptr, &p.clutter_max},
           {"obstacle_gap", &p.obstacle_gap},
           {"route_length_min", &p.route_length_min},
           {"route_length_max", &p.route_length_max},
           {"routes", nullptr, &p.routes},
           {"pedestrians", nullptr, &p.pedestrians},
           {"max_pedestrians", nullptr, &p.max_pedestrians}});
      !s.ok()) return s;
  if (auto it = j.find("kinds"); it != j.end()) {
    if (!it->is_array()) return Status::Error("kinds: expected an array of skeleton names");
    p.kinds.clear();
    for (size_t i = 0; i < it->size(); ++i) {
      if (!(*it)[i].is_string()) return Status::Error(ju::Join("kinds", i) + ": expected a string");
      p.kinds.push_back((*it)[i].get<std::string>());
    }
  }
  if (Status s = p.Validate(); !s.ok()) return s;
  return p;
}

Json ProcParams::ToJson() const {
  return {{"world", world},
          {"corridor_width_min", corridor_width_min},
          {"corridor_width_max", corridor_width_max},
          {"door_width_min", door_width_min},
          {"door_width_max", door_width_max},
          {"wall_thickness_min", wall_thickness_min},
          {"wall_thickness_max", wall_thickness_max},
          {"room_probability", room_probability},
          {"max_rooms", max_rooms},
          {"hall_size_min", hall_size_min},
          {"hall_size_max", hall_size_max},
          {"pillars_min", pillars_min},
          {"pillars_max", pillars_max},
          {"clutter_min", clutter_min},
          {"clutter_max", clutter_max},
          {"obstacle_gap", obstacle_gap},
          {"route_length_min", route_length_min},
          {"route_length_max", route_length_max},
          {"routes", routes},
          {"pedestrians", pedestrians},
          {"max_pedestrians", max_pedestrians},
          {"kinds", kinds}};
}

Status ProcParams::Validate() const {
  auto range = [](const char* name, double v, double lo, double hi, const char* unit) -> Status {
    if (!(v >= lo && v <= hi)) {
      std::ostringstream os;
      os << name << ": " << v << unit << " is outside [" << lo << ", " << hi << "]" << unit;
      return Status::Error(os.str());
    }
    return Status::Ok();
  };
  for (const Status& s : {
           range("world", world, 10, 40, " m"),
           range("corridor_width_min", corridor_width_min, 1.0, 4.0, " m"),
           range("corridor_width_max", corridor_width_max, corridor_width_min, 4.0, " m"),
           range("door_width_min", door_width_min, 0.65, 2.0, " m"),
           range("door_width_max", door_width_max, door_width_min, 2.0, " m"),
           range("wall_thickness_min", wall_thickness_min, 0.1, 2.0, " m"),
           range("wall_thickness_max", wall_thickness_max, wall_thickness_min, 2.0, " m"),
           range("room_probability", room_probability, 0, 1, ""),
           range("max_rooms", max_rooms, 0, 8, ""),
           range("hall_size_min", hall_size_min, 5, world - 2, " m"),
           range("hall_size_max", hall_size_max, hall_size_min, world - 2, " m"),
           range("pillars_min", pillars_min, 0, 20, ""),
           range("pillars_max", pillars_max, pillars_min, 20, ""),
           range("clutter_min", clutter_min, 0, 10, ""),
           range("clutter_max", clutter_max, clutter_min, 10, ""),
           range("obstacle_gap", obstacle_gap, 0.6, 3, " m"),
           range("route_length_min", route_length_min, 2, 100, " m"),
           range("route_length_max", route_length_max, route_length_min, 100, " m"),
           range("routes", routes, 1, 8, ""),
           range("pedestrians", pedestrians, 0, 16, ""),
           range("max_pedestrians", max_pedestrians, pedestrians, 16, "")}) {
    if (!s.ok()) return s;
  }
  if (kinds.empty()) return Status::Error("kinds: must name at least one skeleton (L, T, X, U, hall, flat, rooms)");
  for (size_t i = 0; i < kinds.size(); ++i) {
    const std::string& k = kinds[i];
    if (k != "L" && k != "T" && k != "X" && k != "U" && k != "hall" && k != "flat" && k != "rooms") {
      return Status::Error(ju::Join("kinds", i) + ": unknown skeleton \"" + k + "\" (L, T, X, U, hall, flat, rooms)");
    }
  }
  return Status::Ok();
}

Json ProcFeatures::ToJson() const {
  return {{"kind", kind},           {"corridor_widths", corridor_widths}, {"door_widths", door_widths},
          {"rooms", rooms},         {"pillars", pillars},                 {"clutter", clutter},
          {"attempt", attempt}};
}

// ------------------------------------------------------------------------------------------- generator

namespace {

struct Rect {
  double x0, y0, x1, y1;
  bool Overlaps(const Rect& o, double margin = 0.0) const {  // interiors closer than margin
    return x0 - margin < o.x1 && o.x0 < x1 + margin && y0 - margin < o.y1 && o.y0 < y1 + margin;
  }
  bool Contains(double x, double y) const { return x > x0 && x < x1 && y > y0 && y < y1; }
};


// A corridor arm: a free rectangle along x (horizontal) or y.
struct Arm {
  Rect r;
  bool horizontal;
};

struct Plan {
  std::vector<Rect> free;       // union = free space (before hall obstacles)
  std::vector<Rect> solid;      // obstacles inside free space (pillars, clutter)
  std::vector<Arm> arms;
  std::vector<AreaPlace> places;
  ProcFeatures features;
};

double Round(double v) { return std::round(v * 1000.0) / 1000.0; }  // mm: short, exact documents

class Builder {
 public:
  Builder(const ProcParams& p, Rng& rng) : p_(p), rng_(rng), W_(p.world) {}

  std::string Build(const std::string& kind, Plan* plan) {
    plan_ = plan;
    plan_->features.kind = kind;
    if (kind == "L") L();
    else if (kind == "T") T();
    else if (kind == "X") X();
    else if (kind == "U") U();
    else if (kind == "flat") Flat();
    else if (kind == "rooms") RoomGrid();
    else Hall();
    if (kind != "flat" && kind != "rooms") Rooms();  // the apartments place their own rooms
    return "";
  }

 private:
  double U(double a, double b) { return rng_.Uniform(a, b); }
  double Width() { return Round(U(p_.corridor_width_min, p_.corridor_width_max)); }

  void AddArm(const Rect& r, bool horizontal) {
    Rect c{std::max(0.0, r.x0), std::max(0.0, r.y0), std::min(W_, r.x1), std::min(W_, r.y1)};
    plan_->free.push_back(c);
    plan_->arms.push_back({c, horizontal});
    plan_->features.corridor_widths.push_back(Round(horizontal ? c.y1 - c.y0 : c.x1 - c.x0));
  }
  // Places along an arm's centre line every ~2.5 m, and robot places 0.9 m + half a width inside free ends.
  void ArmPlaces(const Rect& r, bool horizontal, bool end0_free, bool end1_free) {
    const double len = horizontal ? r.x1 - r.x0 : r.y1 - r.y0;
    const double w = horizontal ? r.y1 - r.y0 : r.x1 - r.x0;
    auto at = [&](double s) {
      return horizontal ? Vec2(r.x0 + s, 0.5 * (r.y0 + r.y1)) : Vec2(0.5 * (r.x0 + r.x1), r.y0 + s);
    };
    const double inset = std::min(0.5 * len, 0.9 + 0.25 * w);
    if (end0_free) plan_->places.push_back({at(inset), true});
    if (end1_free) plan_->places.push_back({at(len - inset), true});
    const int n = std::max(1, static_cast<int>(len / 2.5));
    for (int k = 1; k < n; ++k) plan_->places.push_back({at(len * k / n), false});
  }
  double End() { return Round(U(0.0, 2.0)); }  // how far a dead end stops short of the border

  void L() {
    const double w = Width(), w2 = Width();
    const double xc = Round(U(0.3 * W_, 0.7 * W_)), yc = Round(U(0.2 * W_, 0.5 * W_));
    const double e0 = End(), e1 = End();
    AddArm({e0, yc - w / 2, xc + w2 / 2, yc + w / 2}, true);
    AddArm({xc - w2 / 2, yc + w / 2, xc + w2 / 2, W_ - e1}, false);
    ArmPlaces(plan_->arms[0].r, true, true, false);
    ArmPlaces(plan_->arms[1].r, false, false, true);
    plan_->places.push_back({{xc, yc}, false});
  }
  void T() {
    const double w = Width(), w2 = Width();
    const double yc = Round(U(0.4 * W_, 0.6 * W_)), xc = Round(U(0.3 * W_, 0.7 * W_));
    const double e0 = End(), e1 = End(), e2 = End();
    AddArm({e0, yc - w / 2, W_ - e1, yc + w / 2}, true);
    AddArm({xc - w2 / 2, e2, xc + w2 / 2, yc - w / 2}, false);
    ArmPlaces(plan_->arms[0].r, true, true, true);
    ArmPlaces(plan_->arms[1].r, false, true, false);
    plan_->places.push_back({{xc, yc}, false});
  }
  void X() {
    const double w = Width(), w2 = Width();
    const double yc = Round(U(0.35 * W_, 0.65 * W_)), xc = Round(U(0.35 * W_, 0.65 * W_));
    const double e0 = End(), e1 = End(), e2 = End(), e3 = End();
    AddArm({e0, yc - w / 2, W_ - e1, yc + w / 2}, true);
    AddArm({xc - w2 / 2, e2, xc + w2 / 2, yc - w / 2}, false);
    AddArm({xc - w2 / 2, yc + w / 2, xc + w2 / 2, W_ - e3}, false);
    ArmPlaces(plan_->arms[0].r, true, true, true);
    ArmPlaces(plan_->arms[1].r, false, true, false);
    ArmPlaces(plan_->arms[2].r, false, false, true);
    plan_->places.push_back({{xc, yc}, false});
  }
  void U() {
    // Two parallel arms round a solid block, joined at their east ends: a U-turn with two inner corners.
    const double w = Width(), w3 = Width();
    const double block = Round(U(1.0, 5.0));
    const double yc = Round(U(0.5 * W_ - 1.0, 0.5 * W_ + 1.0));
    const double ya = Round(yc - 0.5 * (w + block)), yb = Round(yc + 0.5 * (w + block));
    const double e0 = End(), e1 = End();
    const double xe = Round(U(0.6 * W_, 0.9 * W_));
    AddArm({e0, ya - w / 2, xe - w3, ya + w / 2}, true);
    AddArm({e1, yb - w / 2, xe - w3, yb + w / 2}, true);
    AddArm({xe - w3, ya - w / 2, xe, yb + w / 2}, false);
    ArmPlaces(plan_->arms[0].r, true, true, false);
    ArmPlaces(plan_->arms[1].r, true, true, false);
    plan_->places.push_back({{xe - w3 / 2, ya}, false});
    plan_->places.push_back({{xe - w3 / 2, yb}, false});
  }
  void Hall() {
    const double hw = Round(U(p_.hall_size_min, p_.hall_size_max));
    const double hh = Round(U(p_.hall_size_min, p_.hall_size_max));
    const double x0 = Round(U(1.0, W_ - 1.0 - hw)), y0 = Round(U(1.0, W_ - 1.0 - hh));
    const Rect hall{x0, y0, x0 + hw, y0 + hh};
    plan_->free.push_back(hall);
    // Robot places near the hall's corners, pedestrian places on its sides' midpoints and centre.
    const double in = 1.2;
    for (int k = 0; k < 4; ++k) {
      plan_->places.push_back({{k & 1 ? hall.x1 - in : hall.x0 + in, k & 2 ? hall.y1 - in : hall.y0 + in}, true});
    }
    plan_->places.push_back({{0.5 * (hall.x0 + hall.x1), hall.y0 + in}, false});
    plan_->places.push_back({{0.5 * (hall.x0 + hall.x1), hall.y1 - in}, false});
    plan_->places.push_back({{hall.x0 + in, 0.5 * (hall.y0 + hall.y1)}, false});
    plan_->places.push_back({{hall.x1 - in, 0.5 * (hall.y0 + hall.y1)}, false});
    // Exits: corridors from the west and/or east sides to near the border, through a door or open.
    const bool west = hall.x0 > 3.0, east = W_ - hall.x1 > 3.0;
    for (int side = 0; side < 2; ++side) {
      if (!(side == 0 ? west : east)) continue;
      if ((side == 1 && west) && rng_.Uniform() < 0.4) continue;  // sometimes one exit only
      const double w = Width();
      const double yc = Round(U(hall.y0 + w / 2 + 0.3, hall.y1 - w / 2 - 0.3));
      const bool door = rng_.Uniform() < 0.6;
      const double t = door ? Round(U(p_.wall_thickness_min, p_.wall_thickness_max)) : 0.0;
      const double e = End() * 0.5;
      Rect arm = side == 0 ? Rect{e, yc - w / 2, hall.x0 - t, yc + w / 2} : Rect{hall.x1 + t, yc - w / 2, W_ - e, yc + w / 2};
      if (arm.x1 - arm.x0 < 1.5) continue;
      AddArm(arm, true);
      ArmPlaces(arm, true, side == 0, side == 1);
      if (door) {
        const double d = Round(std::min(w, U(p_.door_width_min, p_.door_width_max)));
        const double dc = Round(U(yc - (w - d) / 2, yc + (w - d) / 2));
        plan_->free.push_back(side == 0 ? Rect{hall.x0 - t, dc - d / 2, hall.x0, dc + d / 2}
                                        : Rect{hall.x1, dc - d / 2, hall.x1 + t, dc + d / 2});
        plan_->features.door_widths.push_back(d);
      }
    }
    HallObstacles(hall);
  }

  // An apartment: a hall (a corridor of corridor_width) with a row of rooms along each side, side by side
  // behind interior walls of wall_thickness, each opening onto the hall through a door of door_width (some
  // slots stay solid: closets, shafts), sometimes a door between neighbouring rooms, and usually a living
  // room across the hall's far end, behind a door or an opening the hall's width. Some rooms hold one piece
  // of furniture against their back wall (at most clutter_max in all).
  void Flat() {
    const double wh = Width();
    const double yc = Round(U(0.4 * W_, 0.6 * W_));
    const double xa = Round(U(0.5, 2.5));
    const double len = Round(U(0.5 * W_, 0.75 * W_));
    const Rect hall{xa, yc - wh / 2, std::min(W_ - 4.0, xa + len), yc + wh / 2};
    AddArm(hall, true);
    ArmPlaces(hall, true, true, false);
    auto door_width = [&](double room) { return Round(std::min(room - 0.4, U(p_.door_width_min, p_.door_width_max))); };
    auto thickness = [&] { return Round(U(p_.wall_thickness_min, p_.wall_thickness_max)); };
    int furniture = 0;
    const int furniture_max = static_cast<int>(rng_.Index(static_cast<size_t>(p_.clutter_max - p_.clutter_min + 1))) + p_.clutter_min;
    for (int side = 0; side < 2; ++side) {
      const double t = thickness();
      // Across-hall coordinate: rooms from the hall wall (qa) outwards, to at most 0.3 m from the border.
      const double qa = side ? hall.y1 : hall.y0;
      const double room_max = side ? W_ - 0.3 - (qa + t) : qa - t - 0.3;
      double x = hall.x0;
      std::optional<Rect> previous;  // the room in the slot before, when that slot holds one
      while (plan_->features.rooms < p_.max_rooms) {
        const double rw = Round(U(2.5, 4.5));
        if (x + rw > hall.x1 + 1e-9) break;
        const double rd = Round(std::min(room_max, U(2.5, 4.5)));
        const double ti = thickness();
        if (rd < 2.2 || rng_.Uniform() < 0.15) {  // a solid slot
          x = Round(x + rw + ti);
          previous.reset();
          continue;
        }
        const Rect room = side ? Rect{x, qa + t, x + rw, qa + t + rd} : Rect{x, qa - t - rd, x + rw, qa - t};
        const double d = door_width(rw);
        if (d < p_.door_width_min) break;
        const double ds = Round(U(room.x0 + 0.2, room.x1 - 0.2 - d));
        plan_->free.push_back(room);
        plan_->free.push_back(side ? Rect{ds, qa, ds + d, qa + t} : Rect{ds, qa - t, ds + d, qa});
        plan_->features.door_widths.push_back(d);
        ++plan_->features.rooms;
        // A door to the previous room of this side through the interior wall, away from the back wall.
        bool linked = false;
        if (previous && rng_.Uniform() < 0.3) {
          const double dl = door_width(std::min(rd, previous->y1 - previous->y0));
          const double near = side ? room.y0 + 0.2 : room.y1 - 0.2 - dl;
          const double far = side ? std::min(room.y1, previous->y1) - 1.2 - dl : std::max(room.y0, previous->y0) + 1.2;
          if (dl >= p_.door_width_min && (side ? far >= near : far <= near)) {
            const double dy = Round(U(std::min(near, far), std::max(near, far)));
            plan_->free.push_back({previous->x1, dy, room.x0, dy + dl});
            plan_->features.door_widths.push_back(dl);
            linked = true;
          }
        }
        // Furniture against the back wall, leaving at least 2.2 m of the room's depth free.
        Rect open = room;
        if (!linked && furniture < furniture_max && rd >= 3.0 && rng_.Uniform() < 0.6) {
          const double bd = Round(std::min(rd - 2.2, U(0.4, 0.9)));
          const double bw = Round(U(0.6, std::min(1.8, rw - 1.0)));
          const double bx = Round(U(room.x0, room.x1 - bw));
          const Rect box = side ? Rect{bx, room.y1 - bd, bx + bw, room.y1} : Rect{bx, room.y0, bx + bw, room.y0 + bd};
          plan_->solid.push_back(box);
          ++plan_->features.clutter;
          ++furniture;
          if (side) open.y1 = box.y0;
          else open.y0 = box.y1;
        }
        RoomPlaces(open);
        previous = room;
        x = Round(x + rw + ti);
      }
    }
    // The living room across the hall's far end.
    if (rng_.Uniform() < 0.7) {
      const double t = thickness();
      const double lw = Round(std::min(W_ - 0.3 - (hall.x1 + t), U(3.5, 5.5)));
      const double lh = Round(U(4.0, 7.0));
      const double ly0 = Round(std::clamp(yc - lh / 2, 0.3, W_ - 0.3 - lh));
      const Rect living{hall.x1 + t, ly0, hall.x1 + t + lw, ly0 + lh};
      bool clear = lw >= 3.0;
      for (const Rect& o : plan_->free) clear = clear && !living.Overlaps(o, p_.wall_thickness_min - 1e-9);
      if (clear) {
        plan_->free.push_back(living);
        if (rng_.Uniform() < 0.4) {
          plan_->free.push_back({hall.x1, hall.y0, hall.x1 + t, hall.y1});  // an opening, no door
        } else {
          const double d = Round(std::min(wh, U(p_.door_width_min, p_.door_width_max)));
          const double dc = Round(U(yc - (wh - d) / 2, yc + (wh - d) / 2));
          plan_->free.push_back({hall.x1, dc - d / 2, hall.x1 + t, dc + d / 2});
          plan_->features.door_widths.push_back(d);
        }
        ++plan_->features.rooms;
        RoomPlaces(living);
      }
    }
  }
  // An apartment without a hall: a grid of 2-3 x 2-3 rooms (2.5-5 m a side, shrunk to fit the world) behind
  // interior walls of wall_thickness, some cells left solid (the outline of a real flat is rarely a
  // rectangle), at most max_rooms. The rooms open into each other: through a door of door_width in every wall
  // of a random spanning tree of the rooms' adjacency, and in a quarter of the other shared walls (loops).
  // A third of the doors sit flush against a corner (one jamb is the side wall); one opening in five is a
  // wall that stops short, leaving a gap of 1.2-2 m at one end. Furniture as in a flat, against an outer
  // wall, kept 1 m from every opening.
  void RoomGrid() {
    auto thickness = [&] { return Round(U(p_.wall_thickness_min, p_.wall_thickness_max)); };
    const int nc = 2 + static_cast<int>(rng_.Index(2)), nr = 2 + static_cast<int>(rng_.Index(2));
    std::vector<double> cw(nc), rh(nr), tx(nc - 1), ty(nr - 1);
    for (double& v : cw) v = Round(U(2.5, 5.0));
    for (double& v : rh) v = Round(U(2.5, 5.0));
    for (double& v : tx) v = thickness();
    for (double& v : ty) v = thickness();
    // Shrunk to fit 0.3 m inside the border (never below 2.5 m a room: 3 x 2.5 + 2 x 0.25 < 16 - 0.6).
    auto fit = [&](std::vector<double>& sizes, const std::vector<double>& walls) {
      double sum = 0, wall = 0;
      for (double v : sizes) sum += v;
      for (double v : walls) wall += v;
      const double room = W_ - 0.6 - wall;
      if (sum > room) {
        for (double& v : sizes) v = Round(std::max(2.5, v * room / sum));
        sum = 0;
        for (double v : sizes) sum += v;
      }
      return sum + wall;
    };
    const double gw = fit(cw, tx), gh = fit(rh, ty);
    const double ox = Round(U(0.3, std::max(0.3, W_ - 0.3 - gw))), oy = Round(U(0.3, std::max(0.3, W_ - 0.3 - gh)));
    std::vector<Rect> cell(static_cast<size_t>(nc * nr));
    for (int j = 0, id = 0; j < nr; ++j) {
      double y = oy;
      for (int k = 0; k < j; ++k) y += rh[k] + ty[k];
      for (int i = 0; i < nc; ++i, ++id) {
        double x = ox;
        for (int k = 0; k < i; ++k) x += cw[k] + tx[k];
        cell[id] = {Round(x), Round(y), Round(x + cw[i]), Round(y + rh[j])};
      }
    }
    const int n = nc * nr;
    auto neighbours = [&](int id) {
      std::vector<int> out;
      const int i = id % nc, j = id / nc;
      if (i > 0) out.push_back(id - 1);
      if (i + 1 < nc) out.push_back(id + 1);
      if (j > 0) out.push_back(id - nc);
      if (j + 1 < nr) out.push_back(id + nc);
      return out;
    };
    std::vector<bool> kept(n, true);
    auto connected = [&] {
      int first = -1, count = 0, seen_count = 0;
      for (int id = 0; id < n; ++id) {
        if (!kept[id]) continue;
        if (first < 0) first = id;
        ++count;
      }
      if (first < 0) return false;
      std::vector<bool> seen(n, false);
      std::vector<int> stack = {first};
      seen[first] = true;
      while (!stack.empty()) {
        const int c = stack.back();
        stack.pop_back();
        ++seen_count;
        for (int m : neighbours(c)) {
          if (!kept[m] || seen[m]) continue;
          seen[m] = true;
          stack.push_back(m);
        }
      }
      return seen_count == count;
    };
    auto kept_count = [&] { return static_cast<int>(std::count(kept.begin(), kept.end(), true)); };
    // Solid cells: each with chance 0.2 while at least 3 rooms stay, then as many as max_rooms needs; a cell
    // whose removal would cut the rooms apart stays.
    for (int pass = 0; pass < 2; ++pass) {
      for (int id = 0; id < n; ++id) {
        const int c = static_cast<int>(rng_.Index(static_cast<size_t>(n)));
        if (!kept[c] || kept_count() <= 3) continue;
        if (pass == 0 ? rng_.Uniform() >= 0.2 : kept_count() <= p_.max_rooms) continue;
        kept[c] = false;
        if (!connected()) kept[c] = true;
      }
    }
    for (int id = 0; id < n && kept_count() > p_.max_rooms; ++id) {
      if (!kept[id]) continue;
      kept[id] = false;
      if (!connected()) kept[id] = true;
    }
    // The walls between kept neighbours, in a random order; a spanning tree of them gets openings, and a
    // quarter of the rest.
    std::vector<std::pair<int, int>> walls;
    for (int id = 0; id < n; ++id) {
      if (!kept[id]) continue;
      for (int m : neighbours(id)) if (m > id && kept[m]) walls.push_back({id, m});
    }
    for (size_t k = walls.size(); k > 1; --k) std::swap(walls[k - 1], walls[rng_.Index(k)]);
    std::vector<int> root(n);
    for (int id = 0; id < n; ++id) root[id] = id;
    std::function<int(int)> find = [&](int v) { return root[v] == v ? v : root[v] = find(root[v]); };
    std::vector<Rect> openings;
    for (auto [a, b] : walls) {
      const bool tree = find(a) != find(b);
      if (tree) root[find(a)] = find(b);
      else if (rng_.Uniform() >= 0.25) continue;
      const Rect& ra = cell[a];
      const Rect& rb = cell[b];
      const bool across_x = b == a + 1;  // side by side: the wall runs along y
      const double lo = across_x ? ra.y0 : ra.x0, hi = across_x ? ra.y1 : ra.x1;
      const double len = hi - lo;
      double s0, s1;
      if (rng_.Uniform() < 0.2 && len >= 2.5) {  // a wall that stops short
        const double gap = Round(U(1.2, std::min(2.0, len - 0.8)));
        const bool at_lo = rng_.Uniform() < 0.5;
        s0 = at_lo ? lo : Round(hi - gap);
        s1 = at_lo ? Round(lo + gap) : hi;
      } else {
        const double d = Round(std::min(len - 0.4, U(p_.door_width_min, p_.door_width_max)));
        const double corner = rng_.Uniform();
        if (corner < 1.0 / 6.0) s0 = lo;
        else if (corner < 1.0 / 3.0) s0 = Round(hi - d);
        else s0 = Round(U(lo + 0.2, hi - 0.2 - d));
        s1 = Round(s0 + d);
        plan_->features.door_widths.push_back(d);
      }
      const Rect o = across_x ? Rect{ra.x1, s0, rb.x0, s1} : Rect{s0, ra.y1, s1, rb.y0};
      plan_->free.push_back(o);
      openings.push_back(o);
    }
    int furniture = 0;
    const int furniture_max =
        static_cast<int>(rng_.Index(static_cast<size_t>(p_.clutter_max - p_.clutter_min + 1))) + p_.clutter_min;
    for (int id = 0; id < n; ++id) {
      if (!kept[id]) continue;
      const Rect& room = cell[id];
      plan_->free.push_back(room);
      ++plan_->features.rooms;
      Rect open = room;
      if (furniture < furniture_max && rng_.Uniform() < 0.6) {
        // Against one of the room's outer walls (no kept neighbour there): 0 west, 1 east, 2 south, 3 north.
        const int i = id % nc, j = id / nc;
        std::vector<int> sides;
        if (i == 0 || !kept[id - 1]) sides.push_back(0);
        if (i + 1 == nc || !kept[id + 1]) sides.push_back(1);
        if (j == 0 || !kept[id - nc]) sides.push_back(2);
        if (j + 1 == nr || !kept[id + nc]) sides.push_back(3);
        if (!sides.empty()) {
          const int side = sides[rng_.Index(sides.size())];
          const bool along_x = side >= 2;  // the wall runs along x
          const double depth = along_x ? room.y1 - room.y0 : room.x1 - room.x0;
          const double span = along_x ? room.x1 - room.x0 : room.y1 - room.y0;
          if (depth >= 3.0 && span >= 2.0) {
            const double bd = Round(std::min(depth - 2.2, U(0.4, 0.9)));
            const double bw = Round(U(0.6, std::min(1.8, span - 1.0)));
            const double lo = along_x ? room.x0 : room.y0;
            const double b0 = Round(U(lo, lo + span - bw));
            Rect box = side == 0   ? Rect{room.x0, b0, room.x0 + bd, b0 + bw}
                       : side == 1 ? Rect{room.x1 - bd, b0, room.x1, b0 + bw}
                       : side == 2 ? Rect{b0, room.y0, b0 + bw, room.y0 + bd}
                                   : Rect{b0, room.y1 - bd, b0 + bw, room.y1};
            bool clear = true;
            for (const Rect& o : openings) clear = clear && !box.Overlaps(o, 1.0);
            if (clear) {
              plan_->solid.push_back(box);
              ++plan_->features.clutter;
              ++furniture;
              if (side == 0) open.x0 = box.x1;
              else if (side == 1) open.x1 = box.x0;
              else if (side == 2) open.y0 = box.y1;
              else open.y1 = box.y0;
            }
          }
        }
      }
      RoomPlaces(open);
    }
  }

  // A room's robot place at its centre and two pedestrian places towards its far corners.
  void RoomPlaces(const Rect& room) {
    const Vec2 centre(0.5 * (room.x0 + room.x1), 0.5 * (room.y0 + room.y1));
    plan_->places.push_back({centre, true});
    const Vec2 half(0.5 * (room.x1 - room.x0) - 0.7, 0.5 * (room.y1 - room.y0) - 0.7);
    plan_->places.push_back({centre + Vec2(half.x(), half.y()), false});
    plan_->places.push_back({centre - Vec2(half.x(), half.y()), false});
  }

  // Pillars and clutter: boxes inside the hall keeping obstacle_gap to each other and to the hall's walls,
  // and off the places (so areas stay free).
  void HallObstacles(const Rect& hall) {
    const double g = p_.obstacle_gap;
    auto fits = [&](const Rect& b) {
      if (b.x0 < hall.x0 + g || b.y0 < hall.y0 + g || b.x1 > hall.x1 - g || b.y1 > hall.y1 - g) return false;
      for (const Rect& o : plan_->solid) if (b.Overlaps(o, g)) return false;
      for (const AreaPlace& pl : plan_->places) {
        if (b.Overlaps(Rect{pl.p.x(), pl.p.y(), pl.p.x(), pl.p.y()}, 1.0)) return false;
      }
      return true;
    };
    const int pillars = p_.pillars_min + static_cast<int>(rng_.Index(p_.pillars_max - p_.pillars_min + 1));
    const int clutter = p_.clutter_min + static_cast<int>(rng_.Index(p_.clutter_max - p_.clutter_min + 1));
    for (int kind = 0; kind < 2; ++kind) {
      const int n = kind == 0 ? pillars : clutter;
      for (int i = 0; i < n; ++i) {
        for (int tries = 0; tries < 40; ++tries) {
          const double sx = Round(kind == 0 ? U(0.3, 0.8) : U(0.6, 2.0));
          const double sy = kind == 0 ? sx : Round(U(0.4, 1.2));
          const double cx = Round(U(hall.x0, hall.x1)), cy = Round(U(hall.y0, hall.y1));
          const Rect b{cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2};
          if (!fits(b)) continue;
          plan_->solid.push_back(b);
          ++(kind == 0 ? plan_->features.pillars : plan_->features.clutter);
          break;
        }
      }
    }
  }

  // Rooms behind doors on either side of corridor arms, kept wall_thickness_min from all other free space.
  void Rooms() {
    const size_t arms = plan_->arms.size();
    for (size_t a = 0; a < arms; ++a) {
      for (int side = 0; side < 2; ++side) {
        if (plan_->features.rooms >= p_.max_rooms) return;
        if (rng_.Uniform() >= p_.room_probability) continue;
        const Arm arm = plan_->arms[a];
        const double t = Round(U(p_.wall_thickness_min, p_.wall_thickness_max));
        const double depth = Round(U(2.5, 5.0)), len = Round(U(2.5, 5.0));
        // Along-arm coordinate s, across-arm coordinate q (room beyond the arm's side `side`).
        const double s0 = arm.horizontal ? arm.r.x0 : arm.r.y0, s1 = arm.horizontal ? arm.r.x1 : arm.r.y1;
        if (s1 - s0 < len) continue;
        const double rs = Round(U(s0, s1 - len));
        const double qa = arm.horizontal ? (side ? arm.r.y1 : arm.r.y0) : (side ? arm.r.x1 : arm.r.x0);
        const double q0 = side ? qa + t : qa - t - depth, q1 = side ? qa + t + depth : qa - t;
        const Rect room = arm.horizontal ? Rect{rs, q0, rs + len, q1} : Rect{q0, rs, q1, rs + len};
        if (room.x0 < 0.3 || room.y0 < 0.3 || room.x1 > W_ - 0.3 || room.y1 > W_ - 0.3) continue;
        bool clear = true;
        for (const Rect& o : plan_->free) clear = clear && !room.Overlaps(o, p_.wall_thickness_min - 1e-9);
        if (!clear) continue;
        const double d = Round(std::min(len - 0.4, U(p_.door_width_min, p_.door_width_max)));
        if (d < p_.door_width_min) continue;
        const double ds = Round(U(rs + 0.2, rs + len - 0.2 - d));
        const double dq0 = side ? qa : qa - t, dq1 = side ? qa + t : qa;
        const Rect door = arm.horizontal ? Rect{ds, dq0, ds + d, dq1} : Rect{dq0, ds, dq1, ds + d};
        bool door_clear = true;
        for (const Rect& o : plan_->free) door_clear = door_clear && !door.Overlaps(o);
        // The door must open onto the arm itself along its whole width.
        const double as0 = arm.horizontal ? arm.r.x0 : arm.r.y0, as1 = arm.horizontal ? arm.r.x1 : arm.r.y1;
        if (!door_clear || ds < as0 || ds + d > as1) continue;
        plan_->free.push_back(room);
        plan_->free.push_back(door);
        plan_->features.door_widths.push_back(d);
        ++plan_->features.rooms;
        RoomPlaces(room);
      }
    }
  }

  const ProcParams& p_;
  Rng& rng_;
  const double W_;
  Plan* plan_ = nullptr;
};

// One of the square's 8 symmetries applied to the whole plan.
void Transform(Plan& plan, int sym, double W) {
  auto pt = [&](double x, double y) {
    if (sym & 1) x = W - x;
    if (sym & 2) y = W - y;
    if (sym & 4) std::swap(x, y);
    return Vec2(x, y);
  };
  auto rect = [&](Rect& r) {
    const Vec2 a = pt(r.x0, r.y0), b = pt(r.x1, r.y1);
    r = {std::min(a.x(), b.x()), std::min(a.y(), b.y()), std::max(a.x(), b.x()), std::max(a.y(), b.y())};
  };
  for (Rect& r : plan.free) rect(r);
  for (Rect& r : plan.solid) rect(r);
  for (AreaPlace& pl : plan.places) pl.p = pt(pl.p.x(), pl.p.y());
}

// The solid complement of the free rectangles in [0, W]^2 as few boxes: cells of the grid of all rectangle
// edges, solid runs along x merged, then runs identical in consecutive rows stacked.
std::vector<Rect> SolidBoxes(const std::vector<Rect>& free, double W) {
  std::vector<double> xs = {0.0, W}, ys = {0.0, W};
  for (const Rect& r : free) {
    xs.push_back(std::clamp(r.x0, 0.0, W)), xs.push_back(std::clamp(r.x1, 0.0, W));
    ys.push_back(std::clamp(r.y0, 0.0, W)), ys.push_back(std::clamp(r.y1, 0.0, W));
  }
  auto uniq = [](std::vector<double>& v) {
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end(), [](double a, double b) { return std::abs(a - b) < 1e-9; }), v.end());
  };
  uniq(xs), uniq(ys);
  const int nx = static_cast<int>(xs.size()) - 1, ny = static_cast<int>(ys.size()) - 1;
  std::vector<uint8_t> solid(static_cast<size_t>(nx) * ny, 1);
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const double cx = 0.5 * (xs[i] + xs[i + 1]), cy = 0.5 * (ys[j] + ys[j + 1]);
      for (const Rect& r : free) {
        if (r.Contains(cx, cy)) {
          solid[static_cast<size_t>(j) * nx + i] = 0;
          break;
        }
      }
    }
  }
  std::vector<Rect> out;
  std::vector<std::pair<int, int>> prev_runs;
  std::vector<size_t> prev_index;
  for (int j = 0; j < ny; ++j) {
    std::vector<std::pair<int, int>> runs;
    for (int i = 0; i < nx;) {
      if (!solid[static_cast<size_t>(j) * nx + i]) { ++i; continue; }
      int k = i;
      while (k < nx && solid[static_cast<size_t>(j) * nx + k]) ++k;
      runs.push_back({i, k});
      i = k;
    }
    std::vector<size_t> index;
    for (const auto& run : runs) {
      auto it = std::find(prev_runs.begin(), prev_runs.end(), run);
      if (it != prev_runs.end()) {
        const size_t b = prev_index[it - prev_runs.begin()];
        out[b].y1 = ys[j + 1];
        index.push_back(b);
      } else {
        out.push_back({xs[run.first], ys[j], xs[run.second], ys[j + 1]});
        index.push_back(out.size() - 1);
      }
    }
    prev_runs = std::move(runs);
    prev_index = std::move(index);
  }
  return out;
}

Json AreaJson(const Vec2& c, double r) { return {{"centre", {Round(c.x()), Round(c.y())}}, {"radius", Round(r)}}; }

Result<ProcLayout> Attempt(const ProcParams& params, const std::string& kind, Rng& rng, const std::string& name,
                           bool test) {
  Plan plan;
  Builder(params, rng).Build(kind, &plan);
  Transform(plan, static_cast<int>(rng.Index(8)), params.world);

  Json walls = Json::array();
  for (const Rect& b : SolidBoxes(plan.free, params.world)) {
    walls.push_back({{"box", {Round(b.x0), Round(b.y0), Round(b.x1), Round(b.y1)}}});
  }
  for (const Rect& b : plan.solid) walls.push_back({{"box", {Round(b.x0), Round(b.y0), Round(b.x1), Round(b.y1)}}});

  // First pass: the walls alone (a placeholder route at a free place), for clearances and distances.
  Json doc = {{"name", name}, {"world", {params.world, params.world}}, {"walls", walls}, {"test", test}};
  Vec2 any = plan.places.empty() ? Vec2(0, 0) : plan.places[0].p;
  doc["robot"] = {{"routes", Json::array({{{"start", AreaJson(any, 0.1)}, {"goal", AreaJson(any, 0.1)}}})}};
  auto walls_only = ParseLayout(doc, name);
  if (!walls_only.ok()) return walls_only.status();
  const Grid& g = (*walls_only)->grid;

  const AreaRules rules{params.routes, params.route_length_min, params.route_length_max, params.pedestrians,
                        params.max_pedestrians};
  auto areas = PlaceAreas(g, plan.places, rules, rng);
  if (!areas.ok()) return areas.status();
  doc["robot"] = (*areas)["robot"];
  doc["pedestrians"] = (*areas)["pedestrians"];
  std::ostringstream desc;
  desc << "Procedural " << kind << " layout";
  if (plan.features.rooms) desc << ", " << plan.features.rooms << " room" << (plan.features.rooms > 1 ? "s" : "");
  if (!plan.features.door_widths.empty()) {
    desc << ", doors";
    for (double d : plan.features.door_widths) desc << " " << d;
    desc << " m";
  }
  if (kind == "flat" || kind == "rooms") {
    if (plan.features.clutter) desc << ", " << plan.features.clutter << " furniture";
  } else if (plan.features.pillars + plan.features.clutter) {
    desc << ", " << plan.features.pillars << " pillars, " << plan.features.clutter << " crates";
  }
  doc["description"] = desc.str();
  auto compiled = ParseLayout(doc, name);
  if (!compiled.ok()) return compiled.status();
  if (Status st = CheckRobotReachesPedestrians(**compiled); !st.ok()) return st;
  ProcLayout out;
  out.doc = std::move(doc);
  out.features = plan.features;
  out.layout = *compiled;
  return out;
}

}  // namespace

Result<ProcLayout> GenerateLayout(uint64_t seed, const ProcParams& params, const std::string& name, bool test) {
  if (Status s = params.Validate(); !s.ok()) return s.Context("procedural params");
  std::string last;
  // The skeleton is the seed's alone, so that retries do not favour the skeletons that pass more often.
  Rng kind_rng(DeriveSeed(seed, 0x6b696e64));
  const std::string kind = params.kinds[kind_rng.Index(params.kinds.size())];
  for (int attempt = 0; attempt < kProcAttempts; ++attempt) {
    Rng rng(attempt == 0 ? seed : DeriveSeed(seed, static_cast<uint64_t>(attempt)));
    auto r = Attempt(params, kind, rng, name, test);
    if (r.ok()) {
      r->features.attempt = attempt;
      return r;
    }
    last = r.status().message();
  }
  return Status::Error(name + ": no valid layout in " + std::to_string(kProcAttempts) +
                       " attempts (last: " + last + ")");
}

ProcParams FlatParams() {
  ProcParams p;
  p.world = 16.0;
  p.corridor_width_min = 1.0;
  p.corridor_width_max = 1.6;
  p.door_width_min = 0.7;
  p.door_width_max = 1.0;
  p.wall_thickness_min = 0.1;
  p.wall_thickness_max = 0.25;
  p.max_rooms = 8;
  p.clutter_min = 0;
  p.clutter_max = 3;
  p.route_length_min = 5.0;
  p.route_length_max = 18.0;
  p.kinds = {"flat"};
  return p;
}

namespace {

// The generated families: name prefix -> parameters.
const std::vector<std::pair<std::string, ProcParams>>& Families() {
  static const std::vector<std::pair<std::string, ProcParams>> families = {
      {"PROC", ProcParams{}}, {"FLAT", FlatParams()}, {"ROOMS", RoomsParams()}};
  return families;
}

// "FLAT-12" -> "FLAT" and the rest after the dash; "" when the name starts with no family's prefix.
std::string FamilyPrefix(const std::string& name, std::string* rest) {
  for (const auto& [prefix, params] : Families()) {
    if (name.size() > prefix.size() + 1 && name.compare(0, prefix.size(), prefix) == 0 && name[prefix.size()] == '-') {
      *rest = name.substr(prefix.size() + 1);
      return prefix;
    }
  }
  return "";
}

}  // namespace

ProcParams RoomsParams() {
  ProcParams p = FlatParams();
  p.kinds = {"rooms"};
  return p;
}

bool ParseGeneratedName(const std::string& name, std::string* prefix, uint64_t* seed) {
  std::string digits;
  const std::string family = FamilyPrefix(name, &digits);
  if (family.empty()) return false;
  if (digits.size() > 10 || (digits.size() > 1 && digits[0] == '0')) return false;
  if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) return false;
  const uint64_t v = std::stoull(digits);
  if (v > kProcMaxSeed) return false;
  *prefix = family;
  *seed = v;
  return true;
}

bool ParseProcName(const std::string& name, uint64_t* seed) {
  std::string prefix;
  return ParseGeneratedName(name, &prefix, seed);
}

std::string ProcName(uint64_t seed) { return "PROC-" + std::to_string(seed); }
std::string FlatName(uint64_t seed) { return "FLAT-" + std::to_string(seed); }
std::string RoomsName(uint64_t seed) { return "ROOMS-" + std::to_string(seed); }

Result<ProcLayout> GenerateNamed(const std::string& name) {
  uint64_t seed = 0;
  std::string prefix;
  if (!ParseGeneratedName(name, &prefix, &seed)) {
    return Status::Error("layout name '" + name +
                         "': not PROC-<seed>, FLAT-<seed> or ROOMS-<seed> with a seed in [0, 2147483647]");
  }
  for (const auto& [family, params] : Families()) {
    if (family == prefix) return GenerateLayout(seed, params, name, seed >= kProcTestFirst);
  }
  return Status::Error("layout name '" + name + "': no family " + prefix);
}

std::vector<std::string> ProcFamily(const std::string& name) {
  uint64_t first = 0;
  std::string rest, tail;
  const std::string prefix = FamilyPrefix(name, &tail);
  if (prefix.empty()) return {};
  if (tail.rfind("TEST-", 0) == 0) first = kProcTestFirst, rest = tail.substr(5);
  else if (tail.rfind("VAL-", 0) == 0) first = kProcValidationFirst, rest = tail.substr(4);
  else return {};
  if (rest.empty() || rest.size() > 4 || rest[0] == '0' ||
      !std::all_of(rest.begin(), rest.end(), [](char c) { return c >= '0' && c <= '9'; })) return {};
  const int n = std::stoi(rest);
  if (n < 1 || n > 1000) return {};
  std::vector<std::string> out;
  for (int i = 0; i < n; ++i) {
    const uint64_t seed = first + static_cast<uint64_t>(i);
    out.push_back(prefix + "-" + std::to_string(seed));
  }
  return out;
}

}  // namespace socnav::layout
