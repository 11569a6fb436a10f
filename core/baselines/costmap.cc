#include "core/baselines/costmap.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace socnav::baselines {

namespace {
constexpr double kLutStep = 0.005;  // m: distance quantum of the cost table
constexpr float kInf = 1e20f;

// Felzenszwalb-Huttenlocher: squared distance transform of f (n samples, unit spacing) into d.
void Edt1d(const float* f, int n, float* d, int* v, float* z) {
  int k = 0;
  v[0] = 0;
  z[0] = -kInf;
  z[1] = kInf;
  for (int q = 1; q < n; ++q) {
    if (f[q] >= kInf) continue;
    if (f[v[k]] >= kInf) {  // nothing finite yet
      v[k] = q;
      continue;
    }
    float s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0f * q - 2.0f * v[k]);
    while (k > 0 && s <= z[k]) {
      --k;
      s = ((f[q] + q * q) - (f[v[k]] + v[k] * v[k])) / (2.0f * q - 2.0f * v[k]);
    }
    ++k;
    v[k] = q;
    z[k] = s;
    z[k + 1] = kInf;
  }
  if (f[v[0]] >= kInf) {
    for (int q = 0; q < n; ++q) d[q] = kInf;
    return;
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[k + 1] < q) ++k;
    const float dq = static_cast<float>(q - v[k]);
    d[q] = dq * dq + f[v[k]];
  }
}

constexpr int32_t kInfInt = std::numeric_limits<int32_t>::max();

// Edt1d's lower envelope in integers, of the parabolas (x - q)^2 + f[q] over the f[q] below `limit` (the
// others, kInfInt among them, left out): the parabolas' apexes in v[0..k], the breakpoint where v[j] takes
// over as the fraction zn[j] / zd[j] (zd > 0), compared by cross-multiplication, so that no division is taken
// and every comparison is exact. Returns k (-1: no parabola). Parabola j is the lowest for the integers q
// from the first one above its breakpoint up to the next one's (the first of two that tie at an integer,
// as Edt1d takes it): the squared distances are exact, and the same integers as Edt1d's float quotients give
// (a breakpoint that is not an integer lies at least 1 / (2n) from one, far above their rounding, and at an
// integer breakpoint both parabolas agree).
int LowerEnvelope(const int32_t* f, int n, int64_t limit, int* v, int64_t* zn, int64_t* zd) {
  int k = -1;
  for (int q = 0; q < n; ++q) {
    if (f[q] >= limit) continue;
    const int64_t fq = f[q] + static_cast<int64_t>(q) * q;
    int64_t num = 0, den = 1;
    while (k >= 0) {
      const int p = v[k];
      num = fq - (f[p] + static_cast<int64_t>(p) * p);
      den = 2 * static_cast<int64_t>(q - p);
      if (k > 0 && num * zd[k] <= zn[k] * den) {
        --k;  // parabola p is nowhere lowest
        continue;
      }
      break;
    }
    ++k;
    v[k] = q;
    zn[k] = num;
    zd[k] = den;
  }
  return k;
}
}  // namespace

uint8_t InflationCost(double d, const CostmapParams& p) {
  if (d <= 1e-9) return kLethalCost;
  if (d <= p.inscribed_radius() + 1e-9) return kInscribedCost;
  if (d > p.inflation_radius) return kFreeCost;
  const double factor = std::exp(-p.cost_scaling_factor * (d - p.inscribed_radius()));
  return static_cast<uint8_t>((kInscribedCost - 1) * factor);
}

Costmap::Costmap(const layout::Layout& layout, const CostmapParams& params)
    : grid_(layout.grid), params_(params), inv_resolution_(1.0 / layout.grid.resolution) {
  const size_t n = grid_.occupied.size();
  lut_.resize(static_cast<size_t>(params_.inflation_radius / kLutStep) + 2);
  for (size_t i = 0; i < lut_.size(); ++i) lut_[i] = InflationCost(i * kLutStep, params_);
  lut_[0] = kLethalCost;
  static_cost_.resize(n);
  for (size_t i = 0; i < n; ++i) {
    static_cost_[i] = grid_.occupied[i] ? kLethalCost : InflationCost(grid_.clearance[i], params_);
  }
  marks_.assign(n, 0);
  bw_ = (grid_.width + kBlockCells - 1) / kBlockCells;
  block_marks_.assign(static_cast<size_t>(bw_) * ((grid_.height + kBlockCells - 1) / kBlockCells), 0);
  // The distances along a beam at which UpdateFromScan samples it, summed step by step as the reference
  // does, up to the first at or past the raytrace range (no beam's reach is longer).
  ray_t_.clear();
  for (double t = 0;; t += grid_.resolution * 0.5) {
    ray_t_.push_back(t);
    if (!(t < params_.raytrace_range)) break;
  }
  wn_ = static_cast<int>(std::ceil(params_.local_size / grid_.resolution));
  window_cost_.assign(static_cast<size_t>(wn_) * wn_, kLethalCost);
  edt_.resize(static_cast<size_t>(wn_) * wn_);
  edt_exact_.resize(edt_.size());
  run_.resize(wn_);
  zn_.resize(wn_ + 1);
  zd_.resize(wn_ + 1);
  tmp_.resize(wn_);
  v_.resize(wn_ + 1);
  z_.resize(wn_ + 2);
  marked_col_.resize(wn_);
  // Squared distances between window cells are integers below 2 * wn^2. A mark e (squared cells) away is
  // sqrt(e) * resolution m away; its cost comes from the table like the static layer's.
  std::vector<double> mark_dist(2 * static_cast<size_t>(wn_) * wn_ + 1);
  mark_cost_.resize(mark_dist.size());
  for (size_t e = 0; e < mark_dist.size(); ++e) {
    const double md = std::sqrt(static_cast<double>(static_cast<float>(e))) * grid_.resolution;
    mark_dist[e] = md;
    const size_t k = static_cast<size_t>(md / kLutStep + 0.5);
    mark_cost_[e] = md <= params_.inscribed_radius() ? kInscribedCost : k < lut_.size() ? lut_[k] : kFreeCost;
  }
  mark_cost_[0] = kLethalCost;  // a marked cell
  // Per map cell, the window's cost formula at d = clearance (the wall alone).
  std::vector<uint8_t> static_lut_cost(n);
  window_static_.resize(n);
  mark_threshold_.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const double d = grid_.clearance[i];
    const size_t k = static_cast<size_t>(d / kLutStep + 0.5);
    static_lut_cost[i] = d <= params_.inscribed_radius() ? kInscribedCost : k < lut_.size() ? lut_[k] : kFreeCost;
    if (static_cost_[i] == kLethalCost) {
      window_static_[i] = kLethalCost;
      mark_threshold_[i] = 0;
      continue;
    }
    // mark_dist is non-decreasing: the wall is at least as near as a mark e away exactly from this e on.
    window_static_[i] = static_lut_cost[i];
    const size_t e = std::lower_bound(mark_dist.begin(), mark_dist.end(), d) - mark_dist.begin();
    mark_threshold_[i] = static_cast<uint32_t>(std::max<size_t>(e, 1));
  }
  floor_cost_.resize(n);
  for (size_t i = 0; i < n; ++i) floor_cost_[i] = std::min(static_cost_[i], static_lut_cost[i]);
  wx0_ = wy0_ = -10 * wn_;  // no window until the first update
}

void Costmap::ClearObstacles() {
  for (int i : mark_list_) marks_[i] = 0;
  mark_list_.clear();
  std::fill(block_marks_.begin(), block_marks_.end(), 0);
  wx0_ = wy0_ = -10 * wn_;
}

uint8_t Costmap::StaticCost(int ix, int iy) const {
  return grid_.InBounds(ix, iy) ? static_cost_[grid_.Index(ix, iy)] : kLethalCost;
}

bool Costmap::Marked(int ix, int iy) const { return grid_.InBounds(ix, iy) && marks_[grid_.Index(ix, iy)]; }

uint8_t Costmap::Cost(int ix, int iy) const {
  if (!grid_.InBounds(ix, iy)) return kLethalCost;
  if (InWindow(ix, iy)) return window_cost_[static_cast<size_t>(iy - wy0_) * wn_ + (ix - wx0_)];
  return static_cost_[grid_.Index(ix, iy)];
}

// UpdateFromScanReference's marks, faster. Clearing a cell that holds no mark changes nothing, so a beam's
// samples may be skipped wherever they lie in a block of the map that holds none: from a sample inside the
// block shrunk by kSkipMargin, every sample up to where the beam leaves the shrunk block lies in the block
// (the margin is far above the rounding of the sample positions and of the cell formula). The samples
// taken are the reference's: the same distances along the beam (ray_t_, summed as the reference sums them)
// and the same position and cell formulae.
void Costmap::UpdateFromScan(const geom::Vec2& position, double heading, const std::vector<float>& ranges, double fov,
                             double range_max) {
  const int n = static_cast<int>(ranges.size());
  if (n < 2) return;
  const double res = grid_.resolution, block = kBlockCells * res;
  const int W = grid_.width, H = grid_.height;
  const double step = res * 0.5;
  beam_dir_.resize(n);
  for (int i = 0; i < n; ++i) {
    const double a = heading - fov / 2 + i * fov / (n - 1);
    beam_dir_[i] = geom::Vec2(std::cos(a), std::sin(a));
  }
  // Clearing first, then marking, as costmap_2d's ObstacleLayer does.
  for (int i = 0; i < n && !mark_list_.empty(); ++i) {
    const geom::Vec2& dir = beam_dir_[i];
    const double reach = std::min<double>(ranges[i] - res, params_.raytrace_range);
    const double inv_x = dir.x() != 0 ? 1.0 / dir.x() : 0.0, inv_y = dir.y() != 0 ? 1.0 / dir.y() : 0.0;
    for (size_t k = 0; ray_t_[k] < reach;) {
      const geom::Vec2 p = position + ray_t_[k] * dir;
      const int ix = CellXOf(p.x()), iy = CellYOf(p.y());
      if (ix < 0 || iy < 0 || ix >= W || iy >= H) {
        ++k;
        continue;
      }
      const int b = (iy >> kBlockShift) * bw_ + (ix >> kBlockShift);
      if (block_marks_[b] > 0) {
        const int idx = iy * W + ix;
        if (marks_[idx]) {
          marks_[idx] = 0;
          --block_marks_[b];
        }
        ++k;
        continue;
      }
      // The block holds no mark: skip to the first sample past where the beam leaves it, shrunk.
      const double x_lo = grid_.origin.x() + (ix >> kBlockShift) * block + kSkipMargin;
      const double y_lo = grid_.origin.y() + (iy >> kBlockShift) * block + kSkipMargin;
      const double x_hi = x_lo + block - 2 * kSkipMargin, y_hi = y_lo + block - 2 * kSkipMargin;
      ++k;
      if (p.x() < x_lo || p.x() > x_hi || p.y() < y_lo || p.y() > y_hi) continue;
      double t_exit = std::numeric_limits<double>::infinity();
      if (dir.x() > 0) t_exit = std::min(t_exit, (x_hi - position.x()) * inv_x);
      if (dir.x() < 0) t_exit = std::min(t_exit, (x_lo - position.x()) * inv_x);
      if (dir.y() > 0) t_exit = std::min(t_exit, (y_hi - position.y()) * inv_y);
      if (dir.y() < 0) t_exit = std::min(t_exit, (y_lo - position.y()) * inv_y);
      // The first sample at or past t_exit (ray_t_[j] is j steps up to rounding), then on from there.
      const double stop = std::min(t_exit, reach);
      size_t j = std::max(k, static_cast<size_t>(std::min(stop / step, static_cast<double>(ray_t_.size() - 1))));
      while (j > k && ray_t_[j - 1] >= stop) --j;
      while (ray_t_[j] < stop) ++j;
      k = j;
    }
  }
  if (!mark_list_.empty()) {
    mark_list_.erase(std::remove_if(mark_list_.begin(), mark_list_.end(), [&](int i) { return !marks_[i]; }),
                     mark_list_.end());
  }
  for (int i = 0; i < n; ++i) {
    const double r = ranges[i];
    if (!(r < range_max - 1e-6 && r < params_.obstacle_range)) continue;
    const geom::Vec2 p = position + r * beam_dir_[i];
    const int ix = CellXOf(p.x()), iy = CellYOf(p.y());
    if (!grid_.InBounds(ix, iy)) continue;
    const int idx = grid_.Index(ix, iy);
    if (!marks_[idx]) {
      marks_[idx] = 1;
      ++block_marks_[(iy >> kBlockShift) * bw_ + (ix >> kBlockShift)];
      mark_list_.push_back(idx);
    }
  }
}

void Costmap::UpdateFromScanReference(const geom::Vec2& position, double heading, const std::vector<float>& ranges,
                                      double fov, double range_max) {
  const int n = static_cast<int>(ranges.size());
  if (n < 2) return;
  const double step = grid_.resolution * 0.5;
  // Clearing first, then marking, as costmap_2d's ObstacleLayer does.
  for (int pass = 0; pass < 2; ++pass) {
    for (int i = 0; i < n; ++i) {
      const double a = heading - fov / 2 + i * fov / (n - 1);
      const geom::Vec2 dir(std::cos(a), std::sin(a));
      const double r = ranges[i];
      if (pass == 0) {
        if (mark_list_.empty()) break;
        const double reach = std::min<double>(r - grid_.resolution, params_.raytrace_range);
        for (double t = 0; t < reach; t += step) {
          const geom::Vec2 p = position + t * dir;
          const int ix = grid_.CellX(p.x()), iy = grid_.CellY(p.y());
          if (grid_.InBounds(ix, iy)) marks_[grid_.Index(ix, iy)] = 0;
        }
      } else if (r < range_max - 1e-6 && r < params_.obstacle_range) {
        const geom::Vec2 p = position + static_cast<double>(r) * dir;
        const int ix = grid_.CellX(p.x()), iy = grid_.CellY(p.y());
        if (!grid_.InBounds(ix, iy)) continue;
        const int idx = grid_.Index(ix, iy);
        if (!marks_[idx]) {
          marks_[idx] = 1;
          mark_list_.push_back(idx);
        }
      }
    }
    if (pass == 0) {
      mark_list_.erase(std::remove_if(mark_list_.begin(), mark_list_.end(), [&](int i) { return !marks_[i]; }),
                       mark_list_.end());
    }
  }
}

void Costmap::UpdateWindow(const geom::Vec2& centre) {
  wx0_ = CellXOf(centre.x()) - wn_ / 2;
  wy0_ = CellYOf(centre.y()) - wn_ / 2;
  // Squared distance (cells) to the nearest mark inside the window.
  std::fill(edt_exact_.begin(), edt_exact_.end(), kInfInt);
  std::fill(marked_col_.begin(), marked_col_.end(), 0);
  bool any = false;
  // A mark's row from a product with 1 / width: idx + 0.5 lies at least 0.5 / width from a multiple of
  // the width, far above the product's rounding.
  const double inv_width = 1.0 / grid_.width;
  for (int idx : mark_list_) {
    const int row = static_cast<int>((idx + 0.5) * inv_width);
    const int ix = idx - row * grid_.width - wx0_, iy = row - wy0_;
    if (ix < 0 || iy < 0 || ix >= wn_ || iy >= wn_) continue;
    edt_exact_[static_cast<size_t>(iy) * wn_ + ix] = 0;
    marked_col_[ix] = 1;
    any = true;
  }
  const int W = grid_.width, H = grid_.height;
  if (!any) {
    // Static costs (lethal off the map), as the reference computes them.
    for (int y = 0; y < wn_; ++y) {
      uint8_t* row = &window_cost_[static_cast<size_t>(y) * wn_];
      const int iy = wy0_ + y;
      if (iy < 0 || iy >= H) {
        std::fill(row, row + wn_, kLethalCost);
        continue;
      }
      for (int x = 0; x < wn_; ++x) {
        const int ix = wx0_ + x;
        row[x] = ix < 0 || ix >= W ? kLethalCost : static_cost_[static_cast<size_t>(iy) * W + ix];
      }
    }
    return;
  }
  // The column pass on marks alone: the squared distance to the nearest mark above or below, from two
  // sweeps (a column without marks stays all kInfInt).
  for (int x = 0; x < wn_; ++x) {
    if (!marked_col_[x]) continue;
    int32_t* col = &edt_exact_[x];
    int last = -(1 << 20);
    for (int y = 0; y < wn_; ++y) {
      if (col[static_cast<size_t>(y) * wn_] == 0) last = y;
      run_[y] = y - last;
    }
    last = 1 << 20;
    for (int y = wn_ - 1; y >= 0; --y) {
      if (col[static_cast<size_t>(y) * wn_] == 0) last = y;
      const int64_t r = std::min(run_[y], last - y);
      col[static_cast<size_t>(y) * wn_] = r < wn_ ? static_cast<int32_t>(r * r) : kInfInt;
    }
  }
  // The row pass, fused with the costs. Off the map a cell is lethal; on it, a marked cell (e = 0) or a
  // static lethal cell is lethal, elsewhere the nearer of the wall and the mark decides: the wall wherever
  // e reaches the cell's threshold. So only the exact e below the row's largest threshold matters, and a
  // parabola whose apex value reaches it is left out of the envelope (every value it gives is at least
  // that): what is left gives the exact e wherever e is below the threshold, and at least the threshold
  // elsewhere.
  for (int y = 0; y < wn_; ++y) {
    uint8_t* crow = &window_cost_[static_cast<size_t>(y) * wn_];
    const int iy = wy0_ + y;
    if (iy < 0 || iy >= H) {
      std::fill(crow, crow + wn_, kLethalCost);
      continue;
    }
    const int xa = std::clamp(-wx0_, 0, wn_), xb = std::clamp(W - wx0_, xa, wn_);
    std::fill(crow, crow + xa, kLethalCost);
    std::fill(crow + xb, crow + wn_, kLethalCost);
    const size_t row0 = static_cast<size_t>(iy) * W;
    const uint32_t* thr = mark_threshold_.data() + row0;
    const uint8_t* wall = window_static_.data() + row0;
    uint32_t limit = 0;
    for (int x = xa; x < xb; ++x) limit = std::max(limit, thr[wx0_ + x]);
    const int32_t* f = &edt_exact_[static_cast<size_t>(y) * wn_];
    const int k = LowerEnvelope(f, wn_, limit, v_.data(), zn_.data(), zd_.data());
    if (k < 0) {
      std::copy(wall + wx0_ + xa, wall + wx0_ + xb, crow + xa);
      continue;
    }
    int j = 0;
    for (int x = xa; x < xb; ++x) {
      while (j < k && zn_[j + 1] < x * zd_[j + 1]) ++j;
      const int64_t dx = x - v_[j];
      const int64_t e = dx * dx + f[v_[j]];
      const int ix = wx0_ + x;
      crow[x] = e >= thr[ix] ? wall[ix] : mark_cost_[e];
    }
  }
}

void Costmap::UpdateWindowReference(const geom::Vec2& centre) {
  wx0_ = grid_.CellX(centre.x()) - wn_ / 2;
  wy0_ = grid_.CellY(centre.y()) - wn_ / 2;
  // Squared distance (cells) to the nearest mark inside the window.
  std::fill(edt_.begin(), edt_.end(), kInf);
  bool any = false;
  for (int idx : mark_list_) {
    const int ix = idx % grid_.width - wx0_, iy = idx / grid_.width - wy0_;
    if (ix < 0 || iy < 0 || ix >= wn_ || iy >= wn_) continue;
    edt_[static_cast<size_t>(iy) * wn_ + ix] = 0;
    any = true;
  }
  if (any) {
    std::vector<float> col(wn_), out(wn_);
    for (int x = 0; x < wn_; ++x) {
      for (int y = 0; y < wn_; ++y) col[y] = edt_[static_cast<size_t>(y) * wn_ + x];
      Edt1d(col.data(), wn_, out.data(), v_.data(), z_.data());
      for (int y = 0; y < wn_; ++y) edt_[static_cast<size_t>(y) * wn_ + x] = out[y];
    }
    for (int y = 0; y < wn_; ++y) {
      float* row = &edt_[static_cast<size_t>(y) * wn_];
      std::copy(row, row + wn_, tmp_.begin());
      Edt1d(tmp_.data(), wn_, row, v_.data(), z_.data());
    }
  }
  const double res = grid_.resolution;
  for (int y = 0; y < wn_; ++y) {
    for (int x = 0; x < wn_; ++x) {
      const int ix = wx0_ + x, iy = wy0_ + y;
      uint8_t& c = window_cost_[static_cast<size_t>(y) * wn_ + x];
      if (!grid_.InBounds(ix, iy)) {
        c = kLethalCost;
        continue;
      }
      const int idx = grid_.Index(ix, iy);
      if (!any || static_cost_[idx] == kLethalCost) {
        c = static_cost_[idx];
        continue;
      }
      const float e = edt_[static_cast<size_t>(y) * wn_ + x];
      if (e == 0) {
        c = kLethalCost;
        continue;
      }
      const double d = std::min<double>(grid_.clearance[idx], std::sqrt(static_cast<double>(e)) * res);
      const size_t k = static_cast<size_t>(d / kLutStep + 0.5);
      c = d <= params_.inscribed_radius() ? kInscribedCost : k < lut_.size() ? lut_[k] : kFreeCost;
    }
  }
}

}  // namespace socnav::baselines
