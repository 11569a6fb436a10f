#include <algorithm>
#include <cmath>
#include <limits>

#include "core/layout/layout.h"
#include "core/layout/layout_internal.h"

namespace socnav::layout {


Vec2 Grid::CellCentre(int ix, int iy) const {
  return origin + Vec2((ix + 0.5) * resolution, (iy + 0.5) * resolution);
}

double Grid::ClearanceAt(const Vec2& p) const {
  const int ix = CellX(p.x()), iy = CellY(p.y());
  return InBounds(ix, iy) ? clearance[Index(ix, iy)] : 0.0;
}

namespace {

// One-dimensional squared distance transform of f (Felzenszwalb and Huttenlocher, 2012) into d.
void DistanceTransform1D(const std::vector<double>& f, std::vector<double>& d, std::vector<int>& v,
                         std::vector<double>& z) {
  const int n = static_cast<int>(f.size());
  const double inf = std::numeric_limits<double>::infinity();
  int k = 0;
  v[0] = 0;
  z[0] = -inf;
  z[1] = inf;
  for (int q = 1; q < n; ++q) {
    if (f[q] == inf) continue;
    while (true) {
      const int p = v[k];
      if (f[p] == inf) {  // the hull so far holds only an infinite parabola: replace it
        v[k] = q;
        z[k] = -inf;
        z[k + 1] = inf;
        break;
      }
      const double s = ((f[q] + double(q) * q) - (f[p] + double(p) * p)) / (2.0 * q - 2.0 * p);
      if (s <= z[k]) {
        if (k == 0) {
          v[0] = q;
          z[0] = -inf;
          z[1] = inf;
          break;
        }
        --k;
        continue;
      }
      ++k;
      v[k] = q;
      z[k] = s;
      z[k + 1] = inf;
      break;
    }
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const int p = v[k];
    d[q] = f[p] == inf ? inf : (double(q) - p) * (double(q) - p) + f[p];
  }
}

}  // namespace

void ComputeClearance(Grid& grid) {
  const int w = grid.width, h = grid.height;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> sq(static_cast<size_t>(w) * h);
  const int n = std::max(w, h);
  std::vector<double> f(n), d(n), z(n + 1);
  std::vector<int> v(n);
  // Columns then rows, in cell units.
  for (int ix = 0; ix < w; ++ix) {
    f.assign(h, 0.0);
    for (int iy = 0; iy < h; ++iy) f[iy] = grid.occupied[grid.Index(ix, iy)] ? 0.0 : inf;
    d.assign(h, 0.0);
    DistanceTransform1D(f, d, v, z);
    for (int iy = 0; iy < h; ++iy) sq[grid.Index(ix, iy)] = d[iy];
  }
  for (int iy = 0; iy < h; ++iy) {
    f.assign(w, 0.0);
    for (int ix = 0; ix < w; ++ix) f[ix] = sq[grid.Index(ix, iy)];
    d.assign(w, 0.0);
    DistanceTransform1D(f, d, v, z);
    for (int ix = 0; ix < w; ++ix) sq[grid.Index(ix, iy)] = d[ix];
  }
  grid.clearance.resize(sq.size());
  // Distance between cell centres, less half a cell: the free cell's centre to the occupied cell's edge.
  for (size_t i = 0; i < sq.size(); ++i) {
    grid.clearance[i] = grid.occupied[i] ? 0.0f
        : static_cast<float>(std::max(0.0, (std::sqrt(sq[i]) - 0.5) * grid.resolution));
  }
}

}  // namespace socnav::layout
