#include "core/layout/map_import.h"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "core/base/json_util.h"
#include "core/base/rng.h"
#include "core/layout/layout_internal.h"

namespace socnav::layout {

namespace ju = json_util;
using Json = nlohmann::json;

Result<MapImportParams> MapImportParams::FromJson(const Json& j) {
  MapImportParams p;
  if (j.is_null()) return p;
  if (!j.is_object()) return Status::Error("map_import: expected an object");
  int seed = static_cast<int>(p.seed);
  if (Status s = ju::ReadNumberFields(j, "map_import",
                                      {{"speckle_size", &p.speckle_size, nullptr, 0, 2},
                                       {"hole_size", &p.hole_size, nullptr, 0, 2},
                                       {"tolerance", &p.tolerance, nullptr, 0, 0.5},
                                       {"place_clearance", &p.place_clearance, nullptr, 0.4, 3},
                                       {"place_spacing", &p.place_spacing, nullptr, 0.5, 20},
                                       {"max_places", nullptr, &p.max_places, 3, 200},
                                       {"routes", nullptr, &p.routes, 1, 16},
                                       {"route_length_min", &p.route_length_min, nullptr, 1, 500},
                                       {"route_length_max", &p.route_length_max, nullptr, 1, 500},
                                       {"pedestrians", nullptr, &p.pedestrians, 0, 64},
                                       {"max_pedestrians", nullptr, &p.max_pedestrians, 0, 64},
                                       {"seed", nullptr, &seed, 0, 2147483647}});
      !s.ok()) return s;
  p.seed = static_cast<uint64_t>(seed);
  if (Status s = p.Validate(); !s.ok()) return s.Context("map_import");
  return p;
}

Status MapImportParams::Validate() const {
  auto bad = [](const std::string& what) { return Status::Error(what); };
  if (!(speckle_size >= 0 && speckle_size <= 2)) return bad("speckle_size: must be in [0, 2] m");
  if (!(hole_size >= 0 && hole_size <= 2)) return bad("hole_size: must be in [0, 2] m");
  if (!(tolerance >= 0 && tolerance <= 0.5)) return bad("tolerance: must be in [0, 0.5] m");
  if (!(place_clearance >= 0.4 && place_clearance <= 3)) return bad("place_clearance: must be in [0.4, 3] m");
  if (!(place_spacing >= 0.5 && place_spacing <= 20)) return bad("place_spacing: must be in [0.5, 20] m");
  if (max_places < 3 || max_places > 200) return bad("max_places: must be in [3, 200]");
  if (routes < 1 || routes > 16) return bad("routes: must be in [1, 16]");
  if (!(route_length_min >= 1 && route_length_min <= 500)) return bad("route_length_min: must be in [1, 500] m");
  if (!(route_length_max >= route_length_min && route_length_max <= 500)) {
    return bad("route_length_max: must be in [route_length_min, 500] m");
  }
  if (pedestrians < 0 || pedestrians > 64) return bad("pedestrians: must be in [0, 64]");
  if (max_pedestrians < pedestrians || max_pedestrians > 64) return bad("max_pedestrians: must be in [pedestrians, 64]");
  return Status::Ok();
}

CleanReport CleanMap(OccupancyMap& map, double speckle_size, double hole_size) {
  CleanReport report;
  const int W = map.width, H = map.height;
  std::vector<int> label(static_cast<size_t>(W) * H, -1);
  std::vector<int> stack, members;
  // Two passes: solid components (cleared when small and clear of the border), then free ones (filled when
  // small). Both on the original classes of pass one's result, 4-connected.
  for (int pass = 0; pass < 2; ++pass) {
    const uint8_t cls = pass == 0 ? 1 : 0;
    const double limit = pass == 0 ? speckle_size : hole_size;
    const int max_cells = static_cast<int>(std::floor(limit / map.resolution + 1e-9));
    if (max_cells < 1) continue;
    std::fill(label.begin(), label.end(), -1);
    for (int start = 0; start < W * H; ++start) {
      if (map.solid[start] != cls || label[start] >= 0) continue;
      int x0 = W, x1 = -1, y0 = H, y1 = -1;
      bool touches_border = false;
      members.clear();
      stack.assign(1, start);
      label[start] = start;
      while (!stack.empty()) {
        const int c = stack.back();
        stack.pop_back();
        members.push_back(c);
        const int cx = c % W, cy = c / W;
        x0 = std::min(x0, cx), x1 = std::max(x1, cx), y0 = std::min(y0, cy), y1 = std::max(y1, cy);
        if (cx == 0 || cy == 0 || cx == W - 1 || cy == H - 1) touches_border = true;
        const int nx[4] = {cx + 1, cx - 1, cx, cx}, ny[4] = {cy, cy, cy + 1, cy - 1};
        for (int k = 0; k < 4; ++k) {
          if (nx[k] < 0 || ny[k] < 0 || nx[k] >= W || ny[k] >= H) continue;
          const int n = ny[k] * W + nx[k];
          if (map.solid[n] != cls || label[n] >= 0) continue;
          label[n] = start;
          stack.push_back(n);
        }
      }
      // Solid touching the border joins the solid outside the image: never a speckle.
      if (pass == 0 && touches_border) continue;
      if (x1 - x0 + 1 > max_cells || y1 - y0 + 1 > max_cells) continue;
      for (int c : members) map.solid[c] = 1 - cls;
      report.cells_changed += static_cast<long>(members.size());
      ++(pass == 0 ? report.speckles_removed : report.holes_filled);
    }
  }
  return report;
}

Result<Json> SampleMapAreas(const Layout& walls, const MapImportParams& params) {
  if (Status s = params.Validate(); !s.ok()) return s.Context("map_import");
  const Grid& g = walls.grid;
  Rng rng(DeriveSeed(params.seed, 0x6d6170));
  std::vector<int> cells;
  for (int i = 0; i < g.width * g.height; ++i) {
    if (g.clearance[i] >= params.place_clearance) cells.push_back(i);
  }
  if (cells.empty()) {
    std::ostringstream os;
    os << "map: no free cell has " << params.place_clearance << " m of clearance (map_import.place_clearance)";
    return Status::Error(os.str());
  }
  for (size_t i = cells.size(); i > 1; --i) std::swap(cells[i - 1], cells[rng.Index(i)]);
  const AreaRules rules{params.routes, params.route_length_min, params.route_length_max, params.pedestrians,
                        params.max_pedestrians};
  // Small floor plans hold few places at place_spacing: the spacing shrinks by a quarter, up to 3 times,
  // until the areas fit.
  double spacing = params.place_spacing;
  Status last;
  size_t candidates = 0;
  for (int attempt = 0; attempt < 4; ++attempt, spacing *= 0.75) {
    std::vector<AreaPlace> places;
    for (int c : cells) {
      const Vec2 p = g.CellCentre(c % g.width, c / g.width);
      bool far = true;
      for (const AreaPlace& q : places) far = far && (q.p - p).norm() >= spacing;
      if (!far) continue;
      places.push_back({p, true});
      if (static_cast<int>(places.size()) >= params.max_places) break;
    }
    candidates = places.size();
    auto areas = PlaceAreas(g, places, rules, rng);
    if (areas.ok()) return *areas;
    last = areas.status();
  }
  return Status::Error("map: cannot place areas (" + last.message() + "; " + std::to_string(candidates) +
                       " candidate places at the last spacing, see map_import)");
}

}  // namespace socnav::layout
