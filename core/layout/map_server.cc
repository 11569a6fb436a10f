#include "core/layout/map_server.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#ifdef SOCNAV_HAVE_PNG
#include <png.h>
#endif

#include "core/layout/layout_internal.h"

namespace socnav::layout {

namespace {

std::string Trim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

std::string Unquote(const std::string& s) {
  if (s.size() >= 2 && (s.front() == '"' || s.front() == '\'') && s.back() == s.front()) return s.substr(1, s.size() - 2);
  return s;
}

bool ParseDouble(const std::string& s, double* out) {
  char* end = nullptr;
  const std::string t = Trim(s);
  if (t.empty()) return false;
  *out = std::strtod(t.c_str(), &end);
  return end && *end == '\0' && std::isfinite(*out);
}

// 8-bit grey image, row 0 at the top; colour images are averaged over their colour channels.
struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> value;   // mean of the colour channels
  std::vector<uint8_t> alpha;   // empty when the image has none
};

// Next token of a PNM header (skips whitespace and # comments).
bool PnmToken(const std::string& d, size_t* at, std::string* tok) {
  size_t i = *at;
  while (i < d.size()) {
    if (std::isspace(static_cast<unsigned char>(d[i]))) {
      ++i;
    } else if (d[i] == '#') {
      while (i < d.size() && d[i] != '\n') ++i;
    } else {
      break;
    }
  }
  size_t j = i;
  while (j < d.size() && !std::isspace(static_cast<unsigned char>(d[j]))) ++j;
  if (j == i) return false;
  *tok = d.substr(i, j - i);
  *at = j;
  return true;
}

Result<Image> ReadPgm(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::Error(path + ": cannot open");
  std::string d((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  size_t at = 0;
  std::string magic, w, h, maxv;
  if (!PnmToken(d, &at, &magic) || (magic != "P5" && magic != "P2")) {
    return Status::Error(path + ": not a PGM image (expected P5 or P2)");
  }
  if (!PnmToken(d, &at, &w) || !PnmToken(d, &at, &h) || !PnmToken(d, &at, &maxv)) {
    return Status::Error(path + ": truncated PGM header");
  }
  Image img;
  img.width = std::atoi(w.c_str());
  img.height = std::atoi(h.c_str());
  const int max_value = std::atoi(maxv.c_str());
  if (img.width <= 0 || img.height <= 0 || img.width > 20000 || img.height > 20000) {
    return Status::Error(path + ": bad image size " + w + " x " + h);
  }
  if (max_value <= 0 || max_value > 255) return Status::Error(path + ": only 8-bit PGM is supported (maxval " + maxv + ")");
  const size_t n = static_cast<size_t>(img.width) * img.height;
  img.value.resize(n);
  if (magic == "P5") {
    ++at;  // the single whitespace after maxval
    if (d.size() < at + n) return Status::Error(path + ": truncated pixel data");
    for (size_t k = 0; k < n; ++k) img.value[k] = static_cast<uint8_t>(static_cast<unsigned char>(d[at + k]) * 255 / max_value);
  } else {
    std::string tok;
    for (size_t k = 0; k < n; ++k) {
      if (!PnmToken(d, &at, &tok)) return Status::Error(path + ": truncated pixel data");
      img.value[k] = static_cast<uint8_t>(std::clamp(std::atoi(tok.c_str()), 0, max_value) * 255 / max_value);
    }
  }
  return img;
}

Result<Image> ReadPng(const std::string& path) {
#ifdef SOCNAV_HAVE_PNG
  png_image png;
  std::memset(&png, 0, sizeof(png));
  png.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&png, path.c_str())) {
    return Status::Error(path + ": cannot read PNG: " + png.message);
  }
  png.format = PNG_FORMAT_RGBA;
  std::vector<uint8_t> rgba(PNG_IMAGE_SIZE(png));
  if (!png_image_finish_read(&png, nullptr, rgba.data(), 0, nullptr)) {
    return Status::Error(path + ": cannot decode PNG: " + png.message);
  }
  Image img;
  img.width = static_cast<int>(png.width);
  img.height = static_cast<int>(png.height);
  const size_t n = static_cast<size_t>(img.width) * img.height;
  img.value.resize(n);
  img.alpha.resize(n);
  for (size_t k = 0; k < n; ++k) {
    img.value[k] = static_cast<uint8_t>((rgba[4 * k] + rgba[4 * k + 1] + rgba[4 * k + 2]) / 3);
    img.alpha[k] = rgba[4 * k + 3];
  }
  return img;
#else
  return Status::Error(path + ": PNG maps need libpng, which this build lacks (convert the map to PGM)");
#endif
}

// A closed loop of points: drops vertices within `tol` of the chord (Douglas-Peucker), anchored at vertex 0
// and the vertex farthest from it.
void Simplify(const std::vector<Vec2>& pts, size_t a, size_t b, double tol, std::vector<uint8_t>* keep) {
  if (b <= a + 1) return;
  double worst = -1.0;
  size_t at = a;
  for (size_t k = a + 1; k < b; ++k) {
    const double d = geom::DistanceToSegment(pts[k], pts[a], pts[b % pts.size()]);
    if (d > worst) worst = d, at = k;
  }
  if (worst > tol) {
    (*keep)[at] = 1;
    Simplify(pts, a, at, tol, keep);
    Simplify(pts, at, b, tol, keep);
  }
}

geom::Polygon SimplifyLoop(const std::vector<Vec2>& pts, double tol) {
  const size_t n = pts.size();
  if (n <= 4 || tol <= 0) return pts;
  size_t far = 0;
  double best = -1.0;
  for (size_t k = 1; k < n; ++k) {
    const double d = (pts[k] - pts[0]).squaredNorm();
    if (d > best) best = d, far = k;
  }
  std::vector<uint8_t> keep(n, 0);
  keep[0] = keep[far] = 1;
  Simplify(pts, 0, far, tol, &keep);
  Simplify(pts, far, n, tol, &keep);
  geom::Polygon out;
  for (size_t k = 0; k < n; ++k) {
    if (keep[k]) out.push_back(pts[k]);
  }
  return out;
}

}  // namespace

Result<OccupancyMap> LoadMapServerMap(const std::string& yaml_path) {
  std::ifstream in(yaml_path);
  if (!in) return Status::Error(yaml_path + ": cannot open");
  std::map<std::string, std::string> kv;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (const size_t hash = line.find('#'); hash != std::string::npos) line = line.substr(0, hash);
    if (Trim(line).empty()) continue;
    const size_t colon = line.find(':');
    if (colon == std::string::npos) {
      return Status::Error(yaml_path + ":" + std::to_string(line_no) + ": expected 'key: value'");
    }
    kv[Trim(line.substr(0, colon))] = Unquote(Trim(line.substr(colon + 1)));
  }
  for (const auto& [k, v] : kv) {
    static const char* kKnown[] = {"image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode"};
    if (std::find_if(std::begin(kKnown), std::end(kKnown), [&](const char* s) { return k == s; }) == std::end(kKnown)) {
      return Status::Error(yaml_path + ": " + k + ": unknown key");
    }
  }
  for (const char* k : {"image", "resolution", "origin", "occupied_thresh", "free_thresh"}) {
    if (!kv.count(k)) return Status::Error(yaml_path + ": " + k + ": required");
  }
  OccupancyMap map;
  if (!ParseDouble(kv["resolution"], &map.resolution) || map.resolution <= 0 || map.resolution > 1.0) {
    return Status::Error(yaml_path + ": resolution: expected a number in (0, 1] m per pixel");
  }
  {
    std::string o = kv["origin"];
    if (o.size() < 2 || o.front() != '[' || o.back() != ']') {
      return Status::Error(yaml_path + ": origin: expected [x, y, yaw]");
    }
    std::stringstream ss(o.substr(1, o.size() - 2));
    std::vector<double> v;
    std::string part;
    while (std::getline(ss, part, ',')) {
      double x;
      if (!ParseDouble(part, &x)) return Status::Error(yaml_path + ": origin: expected [x, y, yaw] of numbers");
      v.push_back(x);
    }
    if (v.size() != 3) return Status::Error(yaml_path + ": origin: expected [x, y, yaw]");
    if (std::abs(v[2]) > 1e-9) return Status::Error(yaml_path + ": origin: a rotated map (yaw != 0) is not supported");
    map.origin = Vec2(v[0], v[1]);
  }
  double negate = 0, occ = 0, fre = 0;
  if (kv.count("negate") && (!ParseDouble(kv["negate"], &negate) || (negate != 0 && negate != 1))) {
    return Status::Error(yaml_path + ": negate: expected 0 or 1");
  }
  if (!ParseDouble(kv["occupied_thresh"], &occ) || occ <= 0 || occ > 1) {
    return Status::Error(yaml_path + ": occupied_thresh: expected a number in (0, 1]");
  }
  if (!ParseDouble(kv["free_thresh"], &fre) || fre < 0 || fre >= occ) {
    return Status::Error(yaml_path + ": free_thresh: expected a number in [0, occupied_thresh)");
  }
  if (kv.count("mode") && kv["mode"] != "trinary") {
    return Status::Error(yaml_path + ": mode: only trinary is supported (got " + kv["mode"] + ")");
  }
  const std::filesystem::path image_path = std::filesystem::path(yaml_path).parent_path() / kv["image"];
  std::string ext = image_path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  Result<Image> img = ext == ".png" ? ReadPng(image_path.string()) : ReadPgm(image_path.string());
  if (!img.ok()) return img.status().Context(yaml_path + ": image");
  map.width = img->width;
  map.height = img->height;
  map.solid.assign(static_cast<size_t>(map.width) * map.height, 1);
  for (int row = 0; row < map.height; ++row) {
    const int iy = map.height - 1 - row;  // image row 0 is the top
    for (int ix = 0; ix < map.width; ++ix) {
      const size_t k = static_cast<size_t>(row) * map.width + ix;
      const double v = img->value[k];
      const double p = negate ? v / 255.0 : (255.0 - v) / 255.0;
      // A transparent pixel is unknown (map_server), and unknown is solid here.
      const bool transparent = !img->alpha.empty() && img->alpha[k] == 0;
      const bool free = !transparent && p < fre;
      map.solid[static_cast<size_t>(iy) * map.width + ix] = free ? 0 : 1;
    }
  }
  return map;
}

std::vector<geom::Polygon> TraceOutlines(const OccupancyMap& map, double tolerance) {
  // Directed unit edges between pixel corners (ix, iy) with the solid on the left; a corner has at most two
  // outgoing edges (where two solid regions touch diagonally).
  const int W = map.width, H = map.height, VW = W + 1;
  auto vid = [VW](int ix, int iy) { return iy * VW + ix; };
  std::vector<int> out(static_cast<size_t>(VW) * (H + 1) * 2, -1);
  auto add = [&](int from, int to) {
    int* o = &out[2 * static_cast<size_t>(from)];
    (o[0] < 0 ? o[0] : o[1]) = to;
  };
  for (int iy = 0; iy < H; ++iy) {
    for (int ix = 0; ix <= W; ++ix) {  // vertical edge at x = ix between pixels (ix-1, iy) and (ix, iy)
      const bool l = map.Solid(ix - 1, iy), r = map.Solid(ix, iy);
      if (l && !r) add(vid(ix, iy), vid(ix, iy + 1));
      if (!l && r) add(vid(ix, iy + 1), vid(ix, iy));
    }
  }
  for (int iy = 0; iy <= H; ++iy) {
    for (int ix = 0; ix < W; ++ix) {  // horizontal edge at y = iy between pixels (ix, iy-1) and (ix, iy)
      const bool below = map.Solid(ix, iy - 1), above = map.Solid(ix, iy);
      if (below && !above) add(vid(ix + 1, iy), vid(ix, iy));
      if (!below && above) add(vid(ix, iy), vid(ix + 1, iy));
    }
  }
  auto count = [&](int v) { return (out[2 * v] >= 0) + (out[2 * v + 1] >= 0); };
  std::vector<geom::Polygon> loops;
  const int num_vertices = VW * (H + 1);
  // Start only at corners with one way out, so that every junction is passed with the left-turn rule.
  for (int pass = 0; pass < 2; ++pass) {
    for (int s = 0; s < num_vertices; ++s) {
      while (count(s) > 0 && (pass == 1 || count(s) == 1)) {
        std::vector<Vec2> corners;
        int at = s, dx0 = 0, dy0 = 0;
        bool first = true;
        do {
          int* o = &out[2 * static_cast<size_t>(at)];
          int slot = o[0] >= 0 ? 0 : 1;
          if (o[0] >= 0 && o[1] >= 0 && !first) {
            // Keep to the edge that turns left (stays round the same solid).
            for (int k = 0; k < 2; ++k) {
              const int dx = o[k] % VW - at % VW, dy = o[k] / VW - at / VW;
              if (dx0 * dy - dy0 * dx > 0) slot = k;
            }
          }
          const int to = o[slot];
          o[slot] = -1;
          if (slot == 0 && o[1] >= 0) std::swap(o[0], o[1]);
          const int dx = to % VW - at % VW, dy = to / VW - at / VW;
          if (first || dx != dx0 || dy != dy0) {
            corners.push_back(map.origin + map.resolution * Vec2(at % VW, at / VW));
          }
          dx0 = dx, dy0 = dy;
          first = false;
          at = to;
        } while (at != s && count(at) > 0);
        // The start was pushed as a corner even when the loop goes straight through it: drop it then.
        if (corners.size() >= 3) {
          const Vec2 a = corners.back(), b = corners[0], c = corners[1];
          const Vec2 u = b - a, v = c - b;
          if (std::abs(u.x() * v.y() - u.y() * v.x()) < 1e-12) corners.erase(corners.begin());
        }
        if (corners.size() >= 3) loops.push_back(SimplifyLoop(corners, tolerance));
      }
    }
  }
  return loops;
}

void BuildLayoutFromMap(const OccupancyMap& map, double tolerance, Layout& layout) {
  layout.world_min = map.origin;
  layout.world_max = map.origin + map.resolution * Vec2(map.width, map.height);
  // Solid pixels as boxes: runs of a row, stacked while the run above is the same (walls stay one box).
  layout.obstacles.clear();
  std::map<std::pair<int, int>, int> open;  // run [x0, x1) -> first row
  auto close_box = [&](int x0, int x1, int y0, int y1) {
    const Vec2 a = map.origin + map.resolution * Vec2(x0, y0), b = map.origin + map.resolution * Vec2(x1, y1);
    layout.obstacles.push_back({{a.x(), a.y()}, {b.x(), a.y()}, {b.x(), b.y()}, {a.x(), b.y()}});
  };
  for (int iy = 0; iy <= map.height; ++iy) {
    std::map<std::pair<int, int>, int> next;
    if (iy < map.height) {
      for (int ix = 0; ix < map.width;) {
        if (!map.Solid(ix, iy)) {
          ++ix;
          continue;
        }
        int end = ix;
        while (end < map.width && map.Solid(end, iy)) ++end;
        auto it = open.find({ix, end});
        next[{ix, end}] = it != open.end() ? it->second : iy;
        if (it != open.end()) open.erase(it);
        ix = end;
      }
    }
    for (const auto& [run, y0] : open) close_box(run.first, run.second, y0, iy);
    open = std::move(next);
  }
  layout.outlines = TraceOutlines(map, tolerance);
  layout.segments.clear();
  for (const auto& poly : layout.outlines) {
    for (size_t i = 0; i < poly.size(); ++i) layout.segments.push_back({poly[i], poly[(i + 1) % poly.size()]});
  }
}

}  // namespace socnav::layout
