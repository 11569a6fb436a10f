// Placing robot routes and pedestrian areas at candidate places (procedural layouts, imported maps).
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <queue>

#include "core/layout/layout_internal.h"

namespace socnav::layout {

using Json = nlohmann::json;

namespace {

constexpr double kRobotRadius = 0.18, kPedRadius = 0.3;
constexpr double kRouteClearance = 0.25;  // m: route lengths are measured here (docs/layouts.md)
constexpr double kRimGap = 0.48;          // m: pedestrian start areas keep this from robot areas, rim to rim

double Round(double v) { return std::round(v * 1000.0) / 1000.0; }
Json AreaJson(const Vec2& c, double r) { return {{"centre", {Round(c.x()), Round(c.y())}}, {"radius", Round(r)}}; }

}  // namespace

// Geodesic distances (m) from `from` over grid cells with clearance >= c, 8-connected; +inf where unreached.
std::vector<float> GeodesicDistances(const Grid& g, const Vec2& from, double c) {
  std::vector<float> dist(g.occupied.size(), std::numeric_limits<float>::infinity());
  const int sx = g.CellX(from.x()), sy = g.CellY(from.y());
  if (!g.InBounds(sx, sy) || g.clearance[g.Index(sx, sy)] < c) return dist;
  using Item = std::pair<float, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> open;
  dist[g.Index(sx, sy)] = 0;
  open.push({0.0f, g.Index(sx, sy)});
  const float r = static_cast<float>(g.resolution), rd = r * 1.41421356f;
  while (!open.empty()) {
    const auto [d, cell] = open.top();
    open.pop();
    if (d > dist[cell]) continue;
    const int cx = cell % g.width, cy = cell / g.width;
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        if (!dx && !dy) continue;
        const int nx = cx + dx, ny = cy + dy;
        if (!g.InBounds(nx, ny)) continue;
        const int n = g.Index(nx, ny);
        if (g.clearance[n] < c) continue;
        const float nd = d + (dx && dy ? rd : r);
        if (nd < dist[n]) {
          dist[n] = nd;
          open.push({nd, n});
        }
      }
    }
  }
  return dist;
}

Result<Json> PlaceAreas(const Grid& g, const std::vector<AreaPlace>& candidates, const AreaRules& rules, Rng& rng) {
  // Places that have room for an area, in the component reachable at a pedestrian's clearance from the place
  // with the most clearance (free space the generator carved is one component unless an obstacle cut it).
  std::vector<AreaPlace> places;
  for (const AreaPlace& pl : candidates) {
    if (g.ClearanceAt(pl.p) >= kPedRadius + 0.15) places.push_back(pl);
  }
  if (places.size() < 3) return Status::Error("fewer than 3 places with room for an area");
  size_t hub = 0;
  for (size_t i = 1; i < places.size(); ++i) {
    if (g.ClearanceAt(places[i].p) > g.ClearanceAt(places[hub].p)) hub = i;
  }
  const std::vector<float> ped_reach = GeodesicDistances(g, places[hub].p, kPedRadius);
  std::vector<AreaPlace> kept;
  for (const AreaPlace& pl : places) {
    if (std::isfinite(ped_reach[g.Index(g.CellX(pl.p.x()), g.CellY(pl.p.y()))])) kept.push_back(pl);
  }
  places = std::move(kept);
  auto robot_radius = [&](const Vec2& c) { return std::clamp(g.ClearanceAt(c) - kRobotRadius - 0.1, 0.1, 0.5); };
  auto ped_radius = [&](const Vec2& c) { return std::clamp(g.ClearanceAt(c) - kPedRadius - 0.1, 0.05, 0.7); };

  // Robot routes: pairs of robot places whose path length (at kRouteClearance) is in range, drawn at random,
  // each place used by one route at most while others remain.
  std::vector<int> robot_places;
  for (size_t i = 0; i < places.size(); ++i) {
    if (places[i].robot) robot_places.push_back(static_cast<int>(i));
  }
  struct Pair { int a, b; double length; };
  std::vector<Pair> pairs;
  for (size_t i = 0; i < robot_places.size(); ++i) {
    const std::vector<float> d = GeodesicDistances(g, places[robot_places[i]].p, kRouteClearance);
    for (size_t j = i + 1; j < robot_places.size(); ++j) {
      const Vec2& q = places[robot_places[j]].p;
      const double len = d[g.Index(g.CellX(q.x()), g.CellY(q.y()))];
      if (len >= rules.route_length_min && len <= rules.route_length_max) {
        pairs.push_back({robot_places[i], robot_places[j], len});
      }
    }
  }
  if (pairs.empty()) return Status::Error("no pair of robot places with a path length in range");
  for (size_t i = pairs.size(); i > 1; --i) std::swap(pairs[i - 1], pairs[rng.Index(i)]);
  std::vector<Pair> routes;
  std::vector<int> used(places.size(), 0);
  for (int pass = 0; pass < 2 && static_cast<int>(routes.size()) < rules.routes; ++pass) {
    for (const Pair& pr : pairs) {
      if (static_cast<int>(routes.size()) >= rules.routes) break;
      if (std::any_of(routes.begin(), routes.end(), [&](const Pair& r) { return r.a == pr.a && r.b == pr.b; })) continue;
      if (pass == 0 && (used[pr.a] || used[pr.b])) continue;
      routes.push_back(pr);
      used[pr.a] = used[pr.b] = 1;
    }
  }
  Json route_json = Json::array();
  std::vector<std::pair<Vec2, double>> robot_areas;
  for (const Pair& r : routes) {
    const Vec2 a = places[r.a].p, b = places[r.b].p;
    robot_areas.push_back({a, robot_radius(a)});
    robot_areas.push_back({b, robot_radius(b)});
    route_json.push_back({{"start", AreaJson(a, robot_radius(a))}, {"goal", AreaJson(b, robot_radius(b))}});
  }

  // Pedestrian starts: places clear of every robot area by kRimGap rim to rim; ends: every place.
  Json starts = Json::array(), ends = Json::array();
  double capacity = 0.0;
  for (const AreaPlace& pl : places) {
    double r = ped_radius(pl.p);
    bool clear = true;
    for (const auto& [c, rr] : robot_areas) {
      // 3 mm spare: centres and radii are rounded to millimetres in the document.
      const double room = (pl.p - c).norm() - rr - kRimGap - 0.003;
      if (room < 0.05) clear = false;
      else r = std::min(r, room);
    }
    ends.push_back(AreaJson(pl.p, ped_radius(pl.p)));
    if (!clear) continue;
    r = std::floor(r * 1000.0) / 1000.0;
    starts.push_back(AreaJson(pl.p, r));
    capacity += std::max(1.0, r * r / (0.65 * 0.65));
  }
  if (starts.empty() || capacity < rules.max_pedestrians) {
    return Status::Error("the pedestrian start areas hold fewer than max_pedestrians");
  }
  return Json{{"robot", {{"routes", route_json}}},
              {"pedestrians", {{"count", rules.pedestrians}, {"max", rules.max_pedestrians}, {"starts", starts},
                               {"ends", ends}}}};
}

Status CheckRobotReachesPedestrians(const Layout& layout) {
  if (layout.pedestrian_starts.empty()) return Status::Ok();
  const Grid& g = layout.grid;
  const std::vector<float> from_ped = GeodesicDistances(g, layout.pedestrian_starts[0].centre, kRobotRadius);
  for (size_t i = 0; i < layout.robot_routes.size(); ++i) {
    for (const Area* a : {&layout.robot_routes[i].start, &layout.robot_routes[i].goal}) {
      const int ix = g.CellX(a->centre.x()), iy = g.CellY(a->centre.y());
      if (!g.InBounds(ix, iy) || !std::isfinite(from_ped[g.Index(ix, iy)])) {
        return Status::Error("robot.routes[" + std::to_string(i) + "]: cut off from the pedestrians' areas");
      }
    }
  }
  return Status::Ok();
}

}  // namespace socnav::layout
