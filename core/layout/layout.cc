#include "core/layout/layout.h"

#include <algorithm>
#include <cassert>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <queue>
#include <sstream>

#include "core/base/json_util.h"
#include "core/layout/layout_internal.h"
#include "core/layout/map_import.h"
#include "core/layout/map_server.h"
#include "core/layout/procedural.h"

namespace socnav::layout {

namespace ju = json_util;
using Json = nlohmann::json;

namespace {

constexpr double kGridResolution = 0.05;  // m
constexpr double kMaxWorld = 200.0;       // m
constexpr double kMinAreaClearance = 0.2; // m: an area's centre must be at least this far from walls
constexpr int kMaxPedestrians = 64;
constexpr double kMapTolerance = 0.05;  // m: how far simplified map walls may depart from the traced pixels

Status ReadPoint(const Json& j, const std::string& path, Vec2* out) {
  if (!j.is_array() || j.size() != 2 || !j[0].is_number() || !j[1].is_number()) {
    return Status::Error(path + ": expected a point [x, y] of two numbers");
  }
  *out = Vec2(j[0].get<double>(), j[1].get<double>());
  if (!std::isfinite(out->x()) || !std::isfinite(out->y())) return Status::Error(path + ": not finite");
  return Status::Ok();
}

Status ReadArea(const Json& j, const std::string& path, Area* out) {
  if (Status s = ju::CheckKeys(j, path, {"centre", "radius"}); !s.ok()) return s;
  if (!j.contains("centre")) return Status::Error(ju::Join(path, "centre") + ": required");
  if (Status s = ReadPoint(j["centre"], ju::Join(path, "centre"), &out->centre); !s.ok()) return s;
  return ju::ReadNumber(j, "radius", path, 0.01, 50.0, &out->radius, true);
}

Status ReadAreas(const Json& parent, const std::string& key, const std::string& path, std::vector<Area>* out) {
  const std::string where = ju::Join(path, key);
  auto it = parent.find(key);
  if (it == parent.end()) return Status::Error(where + ": required");
  if (!it->is_array() || it->empty()) return Status::Error(where + ": expected a non-empty array of areas");
  for (size_t i = 0; i < it->size(); ++i) {
    Area a;
    if (Status s = ReadArea((*it)[i], ju::Join(where, i), &a); !s.ok()) return s;
    out->push_back(a);
  }
  return Status::Ok();
}

geom::Polygon Box(double x0, double y0, double x1, double y1) {
  return {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
}

Status ReadWalls(const Json& doc, Layout& layout, std::vector<geom::Polygon>* boxes,
                 std::vector<geom::Polygon>* polygons) {
  auto it = doc.find("walls");
  if (it == doc.end()) return Status::Ok();  // an open world (e.g. CIRCLE)
  if (!it->is_array()) return Status::Error("walls: expected an array");
  for (size_t i = 0; i < it->size(); ++i) {
    const Json& w = (*it)[i];
    const std::string path = ju::Join("walls", i);
    if (Status s = ju::CheckKeys(w, path, {"box", "polygon", "comment"}); !s.ok()) return s;
    if (w.contains("box") == w.contains("polygon")) {
      return Status::Error(path + ": give exactly one of box [x0, y0, x1, y1] or polygon [[x, y], ...]");
    }
    if (w.contains("box")) {
      const Json& b = w["box"];
      if (!b.is_array() || b.size() != 4 || !std::all_of(b.begin(), b.end(), [](const Json& v) { return v.is_number(); })) {
        return Status::Error(path + ".box: expected [x0, y0, x1, y1]");
      }
      double x0 = b[0], y0 = b[1], x1 = b[2], y1 = b[3];
      if (!(x1 > x0 && y1 > y0)) return Status::Error(path + ".box: needs x1 > x0 and y1 > y0");
      layout.obstacles.push_back(Box(x0, y0, x1, y1));
      boxes->push_back(layout.obstacles.back());
    } else {
      const Json& p = w["polygon"];
      if (!p.is_array() || p.size() < 3) return Status::Error(path + ".polygon: expected at least 3 points");
      geom::Polygon poly;
      for (size_t k = 0; k < p.size(); ++k) {
        Vec2 v;
        if (Status s = ReadPoint(p[k], ju::Join(path + ".polygon", k), &v); !s.ok()) return s;
        poly.push_back(v);
      }
      // Self-intersecting outlines break ORCA and rasterisation (checked first: a symmetric bow tie also has
      // no area, and crossing edges are the reason to name).
      const size_t n = poly.size();
      for (size_t a = 0; a < n; ++a) {
        for (size_t b = a + 2; b < n; ++b) {
          if (a == 0 && b == n - 1) continue;
          if (geom::SegmentsIntersect(poly[a], poly[(a + 1) % n], poly[b], poly[(b + 1) % n])) {
            return Status::Error(path + ".polygon: edges " + std::to_string(a) + " and " + std::to_string(b) +
                                 " cross (the outline must be simple)");
          }
        }
      }
      const double area = geom::SignedArea(poly);
      if (std::abs(area) < 1e-6) return Status::Error(path + ".polygon: has no area");
      if (area < 0) std::reverse(poly.begin(), poly.end());
      polygons->push_back(poly);
      layout.obstacles.push_back(std::move(poly));
    }
  }
  return Status::Ok();
}

// Whether `from` and `to` are joined through cells with clearance >= `clearance`.
bool Connected(const Grid& g, const Vec2& from, const Vec2& to, double clearance) {
  const int sx = g.CellX(from.x()), sy = g.CellY(from.y());
  const int tx = g.CellX(to.x()), ty = g.CellY(to.y());
  if (!g.InBounds(sx, sy) || !g.InBounds(tx, ty)) return false;
  std::vector<uint8_t> seen(g.occupied.size(), 0);
  std::queue<int> open;
  open.push(g.Index(sx, sy));
  seen[g.Index(sx, sy)] = 1;
  const int target = g.Index(tx, ty);
  while (!open.empty()) {
    const int c = open.front();
    open.pop();
    if (c == target) return true;
    const int cx = c % g.width, cy = c / g.width;
    const int dx[4] = {1, -1, 0, 0}, dy[4] = {0, 0, 1, -1};
    for (int k = 0; k < 4; ++k) {
      const int nx = cx + dx[k], ny = cy + dy[k];
      if (!g.InBounds(nx, ny)) continue;
      const int n = g.Index(nx, ny);
      if (seen[n] || g.clearance[n] < clearance) continue;
      seen[n] = 1;
      open.push(n);
    }
  }
  return false;
}

std::string PointText(const Vec2& p) {
  std::ostringstream os;
  os << "(" << p.x() << ", " << p.y() << ")";
  return os.str();
}

Status CheckArea(const Layout& layout, const Area& a, const std::string& path) {
  const Vec2& c = a.centre;
  if (c.x() < layout.world_min.x() || c.y() < layout.world_min.y() || c.x() > layout.world_max.x() ||
      c.y() > layout.world_max.y()) {
    return Status::Error(path + ": centre " + PointText(c) + " is outside the world");
  }
  const double clearance = layout.Clearance(c);
  if (clearance < kMinAreaClearance) {
    return Status::Error(path + ": centre " + PointText(c) +
                         (clearance < 0 ? " is inside a wall" : " is closer than 0.2 m to a wall"));
  }
  return Status::Ok();
}

Status Validate(const Layout& layout) {
  for (size_t i = 0; i < layout.robot_routes.size(); ++i) {
    const std::string path = "robot.routes[" + std::to_string(i) + "]";
    const Route& r = layout.robot_routes[i];
    if (Status s = CheckArea(layout, r.start, path + ".start"); !s.ok()) return s;
    if (Status s = CheckArea(layout, r.goal, path + ".goal"); !s.ok()) return s;
    if (!Connected(layout.grid, r.start.centre, r.goal.centre, kMinAreaClearance)) {
      return Status::Error(path + ": the walls leave no path from start " + PointText(r.start.centre) +
                           " to goal " + PointText(r.goal.centre));
    }
  }
  for (size_t i = 0; i < layout.pedestrian_starts.size(); ++i) {
    if (Status s = CheckArea(layout, layout.pedestrian_starts[i], "pedestrians.starts[" + std::to_string(i) + "]");
        !s.ok()) return s;
  }
  for (size_t i = 0; i < layout.pedestrian_ends.size(); ++i) {
    const std::string path = "pedestrians.ends[" + std::to_string(i) + "]";
    if (Status s = CheckArea(layout, layout.pedestrian_ends[i], path); !s.ok()) return s;
    // Every end must be reachable from the first start at a pedestrian's width.
    if (!layout.pedestrian_starts.empty() &&
        !Connected(layout.grid, layout.pedestrian_starts[0].centre, layout.pedestrian_ends[i].centre, 0.3)) {
      return Status::Error(path + ": no path wide enough for a pedestrian (0.6 m) from pedestrians.starts[0]");
    }
  }
  // And every start joins the first (so a pedestrian spawned anywhere can reach the ends).
  for (size_t i = 1; i < layout.pedestrian_starts.size(); ++i) {
    if (!Connected(layout.grid, layout.pedestrian_starts[0].centre, layout.pedestrian_starts[i].centre, 0.3)) {
      return Status::Error("pedestrians.starts[" + std::to_string(i) +
                           "]: no path wide enough for a pedestrian (0.6 m) to pedestrians.starts[0]");
    }
  }
  // Starting positions must fit: pedestrians (0.3 m) placed without overlap in the start areas.
  double capacity = 0.0;
  for (const Area& a : layout.pedestrian_starts) capacity += std::max(1.0, a.radius * a.radius / (0.65 * 0.65));
  if (layout.max_pedestrians > 0 && layout.max_pedestrians > capacity) {
    std::ostringstream os;
    os << "pedestrians.max: " << layout.max_pedestrians << " pedestrians do not fit in the start areas (room for about "
       << static_cast<int>(capacity) << ")";
    return Status::Error(os.str());
  }
  return Status::Ok();
}

}  // namespace

namespace {
// Whether a polygon with box b may contain p. A point outside the box is outside the polygon: the crossing
// test's horizontal line through it meets no edge (above or below the box) or an even number of edges, all on
// one side (left or right of the box; 1e-6 m keeps the crossings' rounding on that side).
bool MayContain(const Layout::Bounds& b, const Vec2& p) {
  constexpr double kSide = 1e-6;
  return !(p.y() < b.lo.y() || p.y() > b.hi.y() || p.x() < b.lo.x() - kSide || p.x() > b.hi.x() + kSide);
}
}  // namespace

double Layout::Clearance(const Vec2& p) const {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& s : segments) best = std::min(best, geom::DistanceToSegment(p, s.a, s.b));
  return InsideAnObstacle(p) ? -best : best;
}

bool Layout::InsideAnObstacle(const Vec2& p) const {
  // Obstacles whose box lies away from p are skipped (MayContain).
  const bool bounded = obstacle_bounds.size() == obstacles.size();
  for (size_t k = 0; k < obstacles.size(); ++k) {
    if (bounded && !MayContain(obstacle_bounds[k], p)) continue;
    if (geom::PointInPolygon(p, obstacles[k])) return true;
  }
  return false;
}

bool Layout::ClearOf(const Vec2& p, double clearance) const {
  assert(clearance > 0.0);
  // An edge whose box lies farther than the clearance (by more than the distance's rounding) in x or y is
  // farther than the clearance: its nearest point lies in its box.
  const double reach = clearance + 1e-6;
  for (const auto& s : segments) {
    if (p.x() < std::min(s.a.x(), s.b.x()) - reach || p.x() > std::max(s.a.x(), s.b.x()) + reach ||
        p.y() < std::min(s.a.y(), s.b.y()) - reach || p.y() > std::max(s.a.y(), s.b.y()) + reach)
      continue;
    if (geom::DistanceToSegment(p, s.a, s.b) < clearance) return false;
  }
  return !InsideAnObstacle(p);
}

bool SampleInArea(const Layout& l, const Area& area, double clearance, Rng& rng, Vec2* out) {
  for (int k = 0; k < 200; ++k) {
    const double r = area.radius * std::sqrt(rng.Uniform());
    const double a = rng.Uniform(-M_PI, M_PI);
    const Vec2 p = area.centre + r * Vec2(std::cos(a), std::sin(a));
    if (p.x() < l.world_min.x() || p.y() < l.world_min.y() || p.x() > l.world_max.x() || p.y() > l.world_max.y()) continue;
    if (clearance > 0.0 ? l.ClearOf(p, clearance) : l.Clearance(p) >= clearance) {
      *out = p;
      return true;
    }
  }
  return false;
}

void RasteriseObstacles(Layout& layout, double resolution) {
  Grid& g = layout.grid;
  g.resolution = resolution;
  g.origin = layout.world_min;
  const Vec2 size = layout.world_max - layout.world_min;
  g.width = static_cast<int>(std::ceil(size.x() / resolution - 1e-9));
  g.height = static_cast<int>(std::ceil(size.y() / resolution - 1e-9));
  g.occupied.assign(static_cast<size_t>(g.width) * g.height, 0);
  layout.obstacle_bounds.clear();
  for (const auto& poly : layout.obstacles) {
    Layout::Bounds b{Vec2::Constant(std::numeric_limits<double>::infinity()),
                     Vec2::Constant(-std::numeric_limits<double>::infinity())};
    for (const auto& v : poly) b.lo = b.lo.cwiseMin(v), b.hi = b.hi.cwiseMax(v);
    layout.obstacle_bounds.push_back(b);
  }
  // Scanline fill of each polygon by cell centres (even-odd within one polygon).
  for (const auto& poly : layout.obstacles) {
    double ymin = 1e300, ymax = -1e300;
    for (const auto& v : poly) ymin = std::min(ymin, v.y()), ymax = std::max(ymax, v.y());
    const int iy0 = std::max(0, g.CellY(ymin) - 1), iy1 = std::min(g.height - 1, g.CellY(ymax) + 1);
    std::vector<double> xs;
    for (int iy = iy0; iy <= iy1; ++iy) {
      const double y = g.origin.y() + (iy + 0.5) * resolution;
      xs.clear();
      for (size_t i = 0, n = poly.size(), j = n - 1; i < n; j = i++) {
        const Vec2& a = poly[j];
        const Vec2& b = poly[i];
        if ((a.y() > y) != (b.y() > y)) xs.push_back(a.x() + (y - a.y()) * (b.x() - a.x()) / (b.y() - a.y()));
      }
      std::sort(xs.begin(), xs.end());
      for (size_t k = 0; k + 1 < xs.size(); k += 2) {
        const int ix0 = std::max(0, static_cast<int>(std::ceil((xs[k] - g.origin.x()) / resolution - 0.5)));
        const int ix1 = std::min(g.width - 1, static_cast<int>(std::floor((xs[k + 1] - g.origin.x()) / resolution - 0.5)));
        for (int ix = ix0; ix <= ix1; ++ix) g.occupied[g.Index(ix, iy)] = 1;
      }
    }
  }
  // The outermost ring of cells is the world's edge.
  for (int ix = 0; ix < g.width; ++ix) g.occupied[g.Index(ix, 0)] = g.occupied[g.Index(ix, g.height - 1)] = 1;
  for (int iy = 0; iy < g.height; ++iy) g.occupied[g.Index(0, iy)] = g.occupied[g.Index(g.width - 1, iy)] = 1;
  ComputeClearance(g);
}

Result<std::shared_ptr<const Layout>> ParseLayout(const Json& doc, const std::string& source,
                                                  const std::string& base_dir) {
  auto fail = [&](const Status& s) -> Result<std::shared_ptr<const Layout>> { return s.Context(source); };
  if (Status s = ju::CheckKeys(doc, "", {"name", "description", "test", "world", "walls", "map", "map_import", "robot", "pedestrians", "comment"});
      !s.ok()) return fail(s);
  auto layout = std::make_shared<Layout>();
  layout->source = source;
  if (Status s = ju::ReadString(doc, "name", "", &layout->name, true); !s.ok()) return fail(s);
  if (layout->name.empty()) return fail(Status::Error("name: must not be empty"));
  if (Status s = ju::ReadString(doc, "description", "", &layout->description, false); !s.ok()) return fail(s);
  if (Status s = ju::ReadBool(doc, "test", "", &layout->test, false); !s.ok()) return fail(s);

  std::vector<geom::Polygon> boxes, polygons;
  const bool from_map = doc.contains("map");
  if (from_map) {
    // "map": a ROS map_server YAML file (relative to the layout file's folder) instead of world and walls.
    if (doc.contains("world") || doc.contains("walls")) {
      return fail(Status::Error("map: give either map or world and walls, not both"));
    }
    if (!doc["map"].is_string() || doc["map"].get<std::string>().empty()) {
      return fail(Status::Error("map: expected the path of a map_server YAML file"));
    }
    const std::filesystem::path map_path = std::filesystem::path(base_dir) / doc["map"].get<std::string>();
    auto map = LoadMapServerMap(map_path.string());
    if (!map.ok()) return fail(map.status().Context("map"));
    const Vec2 extent = map->resolution * Vec2(map->width, map->height);
    if (extent.x() < 1.0 || extent.y() < 1.0 || extent.x() > kMaxWorld || extent.y() > kMaxWorld) {
      return fail(Status::Error("map: each side must be in [1, 200] m"));
    }
    // "map_import" (or a map without "robot") cleans the map and simplifies its walls within the import's
    // tolerance; without it the map is taken pixel for pixel (the shipped maps).
    const bool auto_areas = !doc.contains("robot");
    MapImportParams import;
    if (doc.contains("map_import")) {
      auto p = MapImportParams::FromJson(doc["map_import"]);
      if (!p.ok()) return fail(p.status());
      import = *p;
    }
    const bool cleaned = auto_areas || doc.contains("map_import");
    if (cleaned) CleanMap(*map, import.speckle_size, import.hole_size);
    BuildLayoutFromMap(*map, cleaned ? import.tolerance : kMapTolerance, *layout);
    if (auto_areas) {
      // No hand-placed areas: sample them on the cleaned map, then compile the completed document (the same
      // cleaning again, so the areas fit the walls they were sampled on).
      RasteriseObstacles(*layout, kGridResolution);
      auto areas = SampleMapAreas(*layout, import);
      if (!areas.ok()) return fail(areas.status());
      Json full = doc;
      full["robot"] = (*areas)["robot"];
      full["pedestrians"] = (*areas)["pedestrians"];
      if (!full.contains("map_import")) full["map_import"] = Json::object();
      return ParseLayout(full, source, base_dir);
    }
  } else {
    // world: [width, height], the world spans [0, width] x [0, height].
    auto world = doc.find("world");
    if (world == doc.end()) return fail(Status::Error("world: required ([width, height] in metres)"));
    Vec2 size;
    if (Status s = ReadPoint(*world, "world", &size); !s.ok()) return fail(s);
    if (size.x() < 1.0 || size.y() < 1.0 || size.x() > kMaxWorld || size.y() > kMaxWorld) {
      return fail(Status::Error("world: each side must be in [1, 200] m"));
    }
    layout->world_max = size;

    if (Status s = ReadWalls(doc, *layout, &boxes, &polygons); !s.ok()) return fail(s);
    // The world's border: four boxes 1 m thick just outside it.
    const double w = size.x(), h = size.y();
    layout->obstacles.push_back(Box(-1, -1, w + 1, 0));
    layout->obstacles.push_back(Box(-1, h, w + 1, h + 1));
    layout->obstacles.push_back(Box(-1, 0, 0, h));
    layout->obstacles.push_back(Box(w, 0, w + 1, h));
    for (size_t k = layout->obstacles.size() - 4; k < layout->obstacles.size(); ++k) {
      boxes.push_back(layout->obstacles[k]);
    }
  }

  // robot: {"routes": [{"start": area, "goal": area}], "reversible": true}
  auto robot = doc.find("robot");
  if (robot == doc.end()) return fail(Status::Error("robot: required"));
  if (Status s = ju::CheckKeys(*robot, "robot", {"routes", "reversible"}); !s.ok()) return fail(s);
  if (Status s = ju::ReadBool(*robot, "reversible", "robot", &layout->routes_reversible, false); !s.ok()) return fail(s);
  auto routes = robot->find("routes");
  if (routes == robot->end() || !routes->is_array() || routes->empty()) {
    return fail(Status::Error("robot.routes: required, a non-empty array of {start, goal}"));
  }
  for (size_t i = 0; i < routes->size(); ++i) {
    const std::string path = ju::Join("robot.routes", i);
    const Json& r = (*routes)[i];
    if (Status s = ju::CheckKeys(r, path, {"start", "goal"}); !s.ok()) return fail(s);
    Route route;
    for (const char* key : {"start", "goal"}) {
      if (!r.contains(key)) return fail(Status::Error(ju::Join(path, key) + ": required"));
    }
    if (Status s = ReadArea(r["start"], path + ".start", &route.start); !s.ok()) return fail(s);
    if (Status s = ReadArea(r["goal"], path + ".goal", &route.goal); !s.ok()) return fail(s);
    layout->robot_routes.push_back(route);
  }

  // pedestrians: {"count": n, "max": m, "starts": [areas], "ends": [areas]}
  auto peds = doc.find("pedestrians");
  if (peds != doc.end()) {
    if (Status s = ju::CheckKeys(*peds, "pedestrians", {"count", "max", "starts", "ends", "paired", "circle"}); !s.ok()) {
      return fail(s);
    }
    long count = 0, max = -1;
    if (Status s = ju::ReadInt(*peds, "count", "pedestrians", 0, kMaxPedestrians, &count, true); !s.ok()) return fail(s);
    if (Status s = ju::ReadInt(*peds, "max", "pedestrians", 0, kMaxPedestrians, &max, false); !s.ok()) return fail(s);
    if (max < 0) max = count;
    if (max < count) return fail(Status::Error("pedestrians.max: smaller than pedestrians.count"));
    layout->default_pedestrians = static_cast<int>(count);
    layout->max_pedestrians = static_cast<int>(max);
    if (Status s = ReadAreas(*peds, "starts", "pedestrians", &layout->pedestrian_starts); !s.ok()) return fail(s);
    if (Status s = ReadAreas(*peds, "ends", "pedestrians", &layout->pedestrian_ends); !s.ok()) return fail(s);
    if (Status s = ju::ReadBool(*peds, "paired", "pedestrians", &layout->pedestrians_paired, false); !s.ok()) return fail(s);
    if (layout->pedestrians_paired && layout->pedestrian_starts.size() != layout->pedestrian_ends.size()) {
      return fail(Status::Error("pedestrians.paired: needs as many ends as starts (ends[i] belongs to starts[i])"));
    }
    if (auto c = peds->find("circle"); c != peds->end()) {
      CircleCrossing& cc = layout->pedestrian_circle;
      if (!c->is_object()) return fail(Status::Error("pedestrians.circle: expected an object"));
      if (Status s = ju::CheckKeys(*c, "pedestrians.circle", {"centre", "radius", "noise", "discomfort"}); !s.ok()) {
        return fail(s);
      }
      if (!c->contains("centre")) return fail(Status::Error("pedestrians.circle.centre: required"));
      if (Status s = ReadPoint((*c)["centre"], "pedestrians.circle.centre", &cc.centre); !s.ok()) return fail(s);
      if (Status s = ju::ReadNumber(*c, "radius", "pedestrians.circle", 0.5, 50.0, &cc.radius, true); !s.ok()) return fail(s);
      if (Status s = ju::ReadNumber(*c, "noise", "pedestrians.circle", 0.0, 5.0, &cc.noise, false); !s.ok()) return fail(s);
      if (Status s = ju::ReadNumber(*c, "discomfort", "pedestrians.circle", 0.0, 2.0, &cc.discomfort, false); !s.ok()) {
        return fail(s);
      }
      if (layout->pedestrians_paired) return fail(Status::Error("pedestrians.circle: not with pedestrians.paired"));
      const double reach = cc.radius + cc.noise + 0.3;
      if (cc.centre.x() - reach < layout->world_min.x() || cc.centre.y() - reach < layout->world_min.y() ||
          cc.centre.x() + reach > layout->world_max.x() || cc.centre.y() + reach > layout->world_max.y()) {
        return fail(Status::Error("pedestrians.circle: the circle, its noise and a pedestrian's radius leave the world"));
      }
      cc.enabled = true;
    }
  }

  if (!from_map) BuildOutlines(*layout, boxes, polygons);
  if (doc.contains("map_import") && !from_map) return fail(Status::Error("map_import: only with map"));
  RasteriseObstacles(*layout, kGridResolution);
  if (Status s = Validate(*layout); !s.ok()) return fail(s);
  if (from_map && doc.contains("map_import")) {
    if (Status s = CheckRobotReachesPedestrians(*layout); !s.ok()) return fail(s);
  }
  return std::shared_ptr<const Layout>(std::move(layout));
}

Result<std::shared_ptr<const Layout>> LoadLayoutFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::Error(path + ": cannot open");
  Json doc = Json::parse(in, nullptr, /*allow_exceptions=*/false, /*ignore_comments=*/false);
  if (doc.is_discarded()) {
    // Re-parse with exceptions for the parser's position message.
    in.clear();
    in.seekg(0);
    try {
      Json again = Json::parse(in);
      (void)again;
    } catch (const std::exception& e) {
      return Status::Error(path + ": malformed JSON: " + e.what());
    }
    return Status::Error(path + ": malformed JSON");
  }
  return ParseLayout(doc, path, std::filesystem::path(path).parent_path().string());
}

std::string LayoutDir() {
  if (const char* d = std::getenv("SOCNAV_LAYOUTS"); d && *d) return d;
  if (const char* r = std::getenv("SOCNAV_ROOT"); r && *r) return std::string(r) + "/layouts";
  return SOCNAV_SOURCE_DIR "/layouts";
}

std::vector<std::string> LayoutNames() {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(LayoutDir(), ec)) {
    if (entry.path().extension() == ".json") names.push_back(entry.path().stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

Result<std::shared_ptr<const Layout>> LoadNamed(const std::string& name) {
  static std::mutex mutex;
  static std::map<std::string, std::shared_ptr<const Layout>> cache;
  const bool plain = !name.empty() && std::all_of(name.begin(), name.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_';
  });
  if (!plain) return Status::Error("layout name '" + name + "': only letters, digits, '-' and '_'");
  std::lock_guard<std::mutex> lock(mutex);
  if (auto it = cache.find(name); it != cache.end()) return it->second;
  if (uint64_t seed = 0; ParseProcName(name, &seed)) {
    // A procedural layout: generated (a few ms), not read from a file.
    auto generated = GenerateNamed(name);
    if (!generated.ok()) return generated.status();
    cache[name] = generated->layout;
    return generated->layout;
  }
  const std::string path = LayoutDir() + "/" + name + ".json";
  if (!std::filesystem::exists(path)) return Status::Error("unknown layout '" + name + "' (no " + path + ")");
  auto loaded = LoadLayoutFile(path);
  if (!loaded.ok()) return loaded.status();
  cache[name] = *loaded;
  return *loaded;
}

const std::vector<std::string>& TrainingSetNames() {
  static const std::vector<std::string> names = {"T1", "T2", "T3", "T4", "PROC", "T1+PROC", "FLAT", "T1+PROC+FLAT",
                                                  "ROOMS", "T1+PROC+FLAT+ROOMS"};
  return names;
}

std::vector<std::string> TrainingSet(const std::string& name) {
  if (name == "T1") return {"WALLS-A", "WALLS-B", "WALLS-F"};
  if (name == "T2") return {"WALLS-A", "WALLS-B", "WALLS-D"};
  if (name == "T3") return {"WALLS-A", "WALLS-D", "WALLS-F"};
  if (name == "T4") return {"WALLS-A", "WALLS-D", "WALLS-E"};
  if (name == "PROC" || name == "T1+PROC") {
    std::vector<std::string> out = name == "PROC" ? std::vector<std::string>{} : TrainingSet("T1");
    for (uint64_t k = 0; k < kProcTrainCount; ++k) out.push_back(ProcName(kProcTrainFirst + k));
    return out;
  }
  // A set named "BASE+FAMILY": BASE's layouts, then FAMILY's.
  auto joined = [](const std::string& base, const std::string& family) {
    std::vector<std::string> out = TrainingSet(base);
    for (const std::string& f : TrainingSet(family)) out.push_back(f);
    return out;
  };
  if (name == "FLAT" || name == "ROOMS") {
    std::vector<std::string> out;
    for (uint64_t k = 0; k < kProcTrainCount; ++k) {
      out.push_back(name == "FLAT" ? FlatName(kProcTrainFirst + k) : RoomsName(kProcTrainFirst + k));
    }
    return out;
  }
  if (name == "T1+PROC+FLAT") return joined("T1+PROC", "FLAT");
  if (name == "T1+PROC+FLAT+ROOMS") return joined("T1+PROC+FLAT", "ROOMS");
  return {};
}

namespace {
Json AreaJson(const Area& a) { return {{"centre", {a.centre.x(), a.centre.y()}}, {"radius", a.radius}}; }
}  // namespace

Json ToDrawingJson(const Layout& layout) {
  Json obstacles = Json::array();
  for (const auto& poly : layout.obstacles) {
    Json p = Json::array();
    for (const auto& v : poly) p.push_back({v.x(), v.y()});
    obstacles.push_back(std::move(p));
  }
  Json routes = Json::array();
  for (const auto& r : layout.robot_routes) routes.push_back({{"start", AreaJson(r.start)}, {"goal", AreaJson(r.goal)}});
  Json starts = Json::array(), ends = Json::array();
  for (const auto& a : layout.pedestrian_starts) starts.push_back(AreaJson(a));
  for (const auto& a : layout.pedestrian_ends) ends.push_back(AreaJson(a));
  return {{"name", layout.name},
          {"description", layout.description},
          {"test", layout.test},
          {"world", {{"min", {layout.world_min.x(), layout.world_min.y()}},
                     {"max", {layout.world_max.x(), layout.world_max.y()}}}},
          {"obstacles", std::move(obstacles)},
          {"robot_routes", std::move(routes)},
          {"pedestrian_starts", std::move(starts)},
          {"pedestrian_ends", std::move(ends)},
          {"default_pedestrians", layout.default_pedestrians},
          {"max_pedestrians", layout.max_pedestrians}};
}

}  // namespace socnav::layout
