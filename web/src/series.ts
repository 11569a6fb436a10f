// Pure data shaping for training curves: smoothing, alignment of seeds on one x grid, mean and band.
// No DOM here, so the maths can be checked on its own.

export type XAxis = "step" | "wall";
export type BandMode = "minmax" | "std" | "none";

/** One (policy, seed) curve with x sorted ascending. */
export interface Line {
  policy: string;
  seed: number;
  xs: number[];
  ys: number[];
}

/** Points as the API gives them: [env_step, value, wall_time]. */
export function toLine(policy: string, seed: number, points: [number, number, number][], xAxis: XAxis): Line {
  const pts = points.filter((p) => Number.isFinite(p[0]) && Number.isFinite(p[1]));
  let xs: number[];
  if (xAxis === "step") {
    xs = pts.map((p) => p[0]);
  } else {
    // wall_time may be seconds since the epoch or since the job started: show elapsed time either way.
    const w0 = pts.length && pts[0][2] > 1e8 ? Math.min(...pts.map((p) => p[2])) : 0;
    xs = pts.map((p) => p[2] - w0);
  }
  const ys = pts.map((p) => p[1]);
  // Stable sort by x (the API sends steps in order; wall times should be too, but do not rely on it).
  const order = xs.map((_, i) => i).sort((a, b) => xs[a] - xs[b] || a - b);
  const sx = order.map((i) => xs[i]);
  // Equal x in one line (wall times rounded alike) would merge two points on the shared grid: nudge the
  // later one by an invisible amount so every stored point stays drawn.
  for (let i = 1; i < sx.length; i++) {
    if (sx[i] <= sx[i - 1]) sx[i] = sx[i - 1] + 1e-9 * Math.max(1, Math.abs(sx[i - 1]));
  }
  return { policy, seed, xs: sx, ys: order.map((i) => ys[i]) };
}

/** Exponential moving average with TensorBoard's bias correction; weight in [0, 1): 0 = raw. */
export function smooth(ys: number[], weight: number): number[] {
  if (!(weight > 0)) return ys.slice();
  const w = Math.min(weight, 0.999);
  const out = new Array<number>(ys.length);
  let last = 0;
  let n = 0;
  for (let i = 0; i < ys.length; i++) {
    last = last * w + (1 - w) * ys[i];
    n++;
    out[i] = last / (1 - Math.pow(w, n));
  }
  return out;
}

/** Sorted union of the lines' x values. */
export function unionX(lines: Line[]): number[] {
  const all: number[] = [];
  for (const l of lines) for (const x of l.xs) all.push(x);
  all.sort((a, b) => a - b);
  const out: number[] = [];
  for (const x of all) if (!out.length || out[out.length - 1] !== x) out.push(x);
  return out;
}

/** The line's values at exactly its own x positions on grid, null elsewhere (grid must contain them). */
export function place(xs: number[], ys: number[], grid: number[]): (number | null)[] {
  const out = new Array<number | null>(grid.length).fill(null);
  let j = 0;
  for (let i = 0; i < xs.length; i++) {
    while (j < grid.length && grid[j] < xs[i]) j++;
    if (j < grid.length && grid[j] === xs[i]) out[j] = ys[i];
  }
  return out;
}

/** Linear interpolation on grid inside [xs[0], xs[last]], null outside (no extrapolation). */
export function interp(xs: number[], ys: number[], grid: number[]): (number | null)[] {
  const out = new Array<number | null>(grid.length).fill(null);
  if (!xs.length) return out;
  let k = 0;
  for (let j = 0; j < grid.length; j++) {
    const x = grid[j];
    if (x < xs[0] || x > xs[xs.length - 1]) continue;
    while (k < xs.length - 2 && xs[k + 1] < x) k++;
    if (xs.length === 1 || x === xs[k]) {
      out[j] = ys[k];
      continue;
    }
    const x0 = xs[k], x1 = xs[k + 1];
    if (x === x1) out[j] = ys[k + 1];
    else out[j] = x1 === x0 ? ys[k] : ys[k] + ((ys[k + 1] - ys[k]) * (x - x0)) / (x1 - x0);
  }
  return out;
}

/** Mean across columns at each grid index, with the band (min..max or mean +- 1 sd); nulls are skipped. */
export function meanBand(cols: (number | null)[][], n: number, mode: BandMode) {
  const mean = new Array<number | null>(n).fill(null);
  const lo = new Array<number | null>(n).fill(null);
  const hi = new Array<number | null>(n).fill(null);
  for (let j = 0; j < n; j++) {
    let s = 0, ss = 0, c = 0, mn = Infinity, mx = -Infinity;
    for (const col of cols) {
      const v = col[j];
      if (v === null || v === undefined) continue;
      s += v;
      ss += v * v;
      c++;
      if (v < mn) mn = v;
      if (v > mx) mx = v;
    }
    if (!c) continue;
    const m = s / c;
    mean[j] = m;
    if (mode === "minmax") {
      lo[j] = mn;
      hi[j] = mx;
    } else if (mode === "std") {
      const sd = c > 1 ? Math.sqrt(Math.max(0, (ss - c * m * m) / (c - 1))) : 0;
      lo[j] = m - sd;
      hi[j] = m + sd;
    }
  }
  return { mean, lo, hi };
}

export interface PolicyCurves {
  policy: string;
  seeds: { seed: number; raw: (number | null)[]; shown: (number | null)[] }[];
  mean: (number | null)[];
  lo: (number | null)[];
  hi: (number | null)[];
}

/**
 * Shapes lines of several policies for one chart: a shared x grid (union of all x), each seed placed at its
 * own x (raw and smoothed), and per policy the mean and band of the smoothed seeds, interpolated on the
 * grid points the policy covers. The mean over a single seed is that seed.
 */
export function shape(lines: Line[], smoothing: number, band: BandMode) {
  const x = unionX(lines);
  const byPolicy = new Map<string, Line[]>();
  for (const l of lines) {
    if (!byPolicy.has(l.policy)) byPolicy.set(l.policy, []);
    byPolicy.get(l.policy)!.push(l);
  }
  const policies: PolicyCurves[] = [];
  for (const [policy, ls] of byPolicy) {
    ls.sort((a, b) => a.seed - b.seed);
    const seeds = [];
    const cols: (number | null)[][] = [];
    for (const l of ls) {
      const sm = smooth(l.ys, smoothing);
      seeds.push({ seed: l.seed, raw: place(l.xs, l.ys, x), shown: place(l.xs, sm, x) });
      cols.push(interp(l.xs, sm, x));
    }
    const { mean, lo, hi } = meanBand(cols, x.length, band);
    policies.push({ policy, seeds, mean, lo, hi });
  }
  return { x, policies };
}
