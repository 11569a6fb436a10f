// Merging axis-aligned boxes into the outline of their union, exactly, on the grid of their coordinates.
#include <algorithm>
#include <map>

#include "core/layout/layout_internal.h"

namespace socnav::layout {

namespace {

// Cell (i, j) of the compressed grid spans [xs[i], xs[i+1]] x [ys[j], ys[j+1]]. Cells beyond the grid count as
// solid (the world's border boxes surround everything).
std::vector<geom::Polygon> MergeBoxes(const std::vector<geom::Polygon>& boxes) {
  std::vector<double> xs, ys;
  for (const auto& b : boxes) {
    for (const auto& v : b) {
      xs.push_back(v.x());
      ys.push_back(v.y());
    }
  }
  std::sort(xs.begin(), xs.end());
  xs.erase(std::unique(xs.begin(), xs.end()), xs.end());
  std::sort(ys.begin(), ys.end());
  ys.erase(std::unique(ys.begin(), ys.end()), ys.end());
  const int nx = static_cast<int>(xs.size()) - 1, ny = static_cast<int>(ys.size()) - 1;
  if (nx < 1 || ny < 1) return {};
  std::vector<uint8_t> solid(static_cast<size_t>(nx) * ny, 0);
  for (const auto& b : boxes) {
    const double x0 = b[0].x(), y0 = b[0].y(), x1 = b[2].x(), y1 = b[2].y();
    const int i0 = static_cast<int>(std::lower_bound(xs.begin(), xs.end(), x0) - xs.begin());
    const int i1 = static_cast<int>(std::lower_bound(xs.begin(), xs.end(), x1) - xs.begin());
    const int j0 = static_cast<int>(std::lower_bound(ys.begin(), ys.end(), y0) - ys.begin());
    const int j1 = static_cast<int>(std::lower_bound(ys.begin(), ys.end(), y1) - ys.begin());
    for (int j = j0; j < j1; ++j) {
      for (int i = i0; i < i1; ++i) solid[static_cast<size_t>(j) * nx + i] = 1;
    }
  }
  auto is_solid = [&](int i, int j) {
    return i < 0 || j < 0 || i >= nx || j >= ny || solid[static_cast<size_t>(j) * nx + i];
  };
  // Directed unit edges between grid vertices (i, j), solid on the left.
  using Key = std::pair<int, int>;
  std::multimap<Key, Key> next;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i <= nx; ++i) {  // vertical edge at x = xs[i] between cells (i-1, j) and (i, j)
      const bool l = is_solid(i - 1, j), r = is_solid(i, j);
      if (l && !r) next.insert({{i, j}, {i, j + 1}});   // solid on -x: go up
      if (!l && r) next.insert({{i, j + 1}, {i, j}});   // solid on +x: go down
    }
  }
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i < nx; ++i) {  // horizontal edge at y = ys[j] between cells (i, j-1) and (i, j)
      const bool below = is_solid(i, j - 1), above = is_solid(i, j);
      if (below && !above) next.insert({{i + 1, j}, {i, j}});  // solid below: go -x
      if (!below && above) next.insert({{i, j}, {i + 1, j}});  // solid above: go +x
    }
  }
  std::vector<geom::Polygon> loops;
  while (!next.empty()) {
    std::vector<Key> chain;
    Key start = next.begin()->first, at = start;
    Key prev_dir{0, 0};
    do {
      auto range = next.equal_range(at);
      if (range.first == range.second) break;  // cannot happen on a closed boundary
      // Where two loops touch at a corner, keep to the one that turns left (stays round the same solid).
      auto pick = range.first;
      if (std::next(range.first) != range.second) {
        for (auto it = range.first; it != range.second; ++it) {
          const Key d{it->second.first - at.first, it->second.second - at.second};
          if (prev_dir.first * d.second - prev_dir.second * d.first > 0) pick = it;
        }
      }
      chain.push_back(at);
      prev_dir = {pick->second.first - at.first, pick->second.second - at.second};
      const Key to = pick->second;
      next.erase(pick);
      at = to;
    } while (at != start);
    // Keep only the corners (drop vertices where the direction does not change).
    geom::Polygon loop;
    const size_t n = chain.size();
    for (size_t k = 0; k < n; ++k) {
      const Key& a = chain[(k + n - 1) % n];
      const Key& b = chain[k];
      const Key& c = chain[(k + 1) % n];
      const long cross = static_cast<long>(b.first - a.first) * (c.second - b.second) -
                         static_cast<long>(b.second - a.second) * (c.first - b.first);
      if (cross != 0) loop.emplace_back(xs[b.first], ys[b.second]);
    }
    if (loop.size() >= 3) loops.push_back(std::move(loop));
  }
  return loops;
}

}  // namespace

void BuildOutlines(Layout& layout, const std::vector<geom::Polygon>& boxes, const std::vector<geom::Polygon>& polygons) {
  layout.outlines = MergeBoxes(boxes);
  for (const auto& p : polygons) layout.outlines.push_back(p);
  layout.segments.clear();
  for (const auto& poly : layout.outlines) {
    for (size_t i = 0; i < poly.size(); ++i) layout.segments.push_back({poly[i], poly[(i + 1) % poly.size()]});
  }
}

}  // namespace socnav::layout
