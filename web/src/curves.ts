// Training-curve charts (uPlot): one chart per metric, policies overlaid, a thin line per seed and the
// mean with a band across seeds. Data shaping lives in series.ts.
import uPlot from "uplot";
import type { CurveSeries } from "./api";
import { probe } from "./probe";
import { BandMode, Line, XAxis, shape, toLine } from "./series";
import { alpha, colour, fmtDuration, fmtSteps, h } from "./util";

export interface CurveOptions {
  smoothing: number;
  xAxis: XAxis;
  band: BandMode;
  showSeeds: boolean;
}

interface SeriesMeta {
  policy: string;
  seed: number | null;
  kind: "seed" | "mean" | "band";
}

/** Stable colour per policy name across charts: order of first appearance in the experiment. */
export class PolicyColours {
  private order: string[] = [];
  get(policy: string): string {
    let i = this.order.indexOf(policy);
    if (i < 0) {
      this.order.push(policy);
      i = this.order.length - 1;
    }
    return colour(i);
  }
}

export class CurveChart {
  readonly el: HTMLDivElement;
  private plotEl: HTMLDivElement;
  private readout: HTMLDivElement;
  private legend: HTMLDivElement;
  private u: uPlot | null = null;
  private structure = "";
  private meta: SeriesMeta[] = [];
  private hidden = new Set<string>();
  private series: CurveSeries[] = [];
  private resize: ResizeObserver;
  private t0 = 0;

  constructor(
    readonly metric: string,
    readonly title: string,
    private colours: PolicyColours,
    private opts: CurveOptions,
    private yFormat: (v: number) => string = (v) => (Math.abs(v) >= 100 ? v.toFixed(0) : v.toPrecision(3)),
    private yRange: [number, number] | null = null,
  ) {
    this.plotEl = h("div", { class: "plot" });
    this.readout = h("div", { class: "readout muted" }, "\u00a0");
    this.legend = h("div", { class: "legend" });
    this.el = h("div", { class: "chart", "data-metric": metric },
      h("h3", null, title), this.legend, this.plotEl, this.readout);
    this.resize = new ResizeObserver(() => {
      if (this.u) this.u.setSize(this.size());
    });
    this.resize.observe(this.el);
  }

  destroy(): void {
    this.resize.disconnect();
    this.u?.destroy();
    this.u = null;
    delete probe.charts[this.metric];
    delete probe.plots[this.metric];
  }

  setOptions(opts: CurveOptions): void {
    this.opts = opts;
    this.update(this.series);
  }

  private size() {
    const w = Math.max(320, this.el.clientWidth - 8);
    return { width: w, height: Math.round(Math.min(320, Math.max(220, w * 0.42))) };
  }

  /** Draws (or redraws) the chart from the API's series for this metric. Returns ms spent. */
  update(all: CurveSeries[]): number {
    const t0 = performance.now();
    this.t0 = t0;
    this.series = all;
    const mine = all.filter((s) => s.name === this.metric && s.points.length);
    const lines: Line[] = mine.map((s) => toLine(s.policy, s.seed ?? 0, s.points, this.opts.xAxis));
    if (!lines.length) {
      this.u?.destroy();
      this.u = null;
      delete probe.plots[this.metric];
      this.structure = "";
      this.plotEl.replaceChildren(h("div", { class: "empty muted" }, "No points yet."));
      this.legend.replaceChildren();
      probe.charts[this.metric] = { x: [], series: [], raw: [], xAxis: this.opts.xAxis };
      return performance.now() - t0;
    }
    const { x, policies } = shape(lines, this.opts.smoothing, this.opts.band);
    probe.timings[`shape:${this.metric}`] = performance.now() - t0;

    const data: (number | null)[][] = [x];
    const meta: SeriesMeta[] = [{ policy: "", seed: null, kind: "seed" }];
    const series: uPlot.Series[] = [{ label: this.opts.xAxis === "step" ? "env steps" : "wall time" }];
    const bands: uPlot.Band[] = [];
    const sparse = x.length < 60;
    for (const p of policies) {
      const c = this.colours.get(p.policy);
      const show = !this.hidden.has(p.policy);
      for (const s of p.seeds) {
        data.push(s.shown);
        meta.push({ policy: p.policy, seed: s.seed, kind: "seed" });
        series.push({
          label: `${p.policy} seed ${s.seed}`,
          stroke: alpha(c, p.seeds.length > 4 ? 0.3 : p.seeds.length > 1 ? 0.45 : 0.9),
          width: p.seeds.length > 1 ? 1 : 1.75,
          spanGaps: true,
          points: { show: sparse && p.seeds.length === 1, size: 4 },
          show: show && (this.opts.showSeeds || p.seeds.length === 1),
        });
      }
      if (p.seeds.length > 1) {
        const base = data.length;
        data.push(p.mean);
        meta.push({ policy: p.policy, seed: null, kind: "mean" });
        series.push({
          label: `${p.policy} mean`, stroke: c, width: 2.5, spanGaps: true,
          points: { show: sparse, size: 5, fill: c }, show,
        });
        if (this.opts.band !== "none") {
          data.push(p.hi, p.lo);
          meta.push({ policy: p.policy, seed: null, kind: "band" }, { policy: p.policy, seed: null, kind: "band" });
          series.push(
            { label: `${p.policy} band hi`, stroke: "transparent", width: 0, spanGaps: true, points: { show: false }, show },
            { label: `${p.policy} band lo`, stroke: "transparent", width: 0, spanGaps: true, points: { show: false }, show },
          );
          bands.push({ series: [base + 1, base + 2], fill: alpha(c, 0.15) });
        }
      }
    }

    const structure = JSON.stringify([this.opts, series.map((s) => s.label)]);
    if (this.u && structure === this.structure) {
      this.u.setData(data as uPlot.AlignedData);
    } else {
      this.u?.destroy();
      this.structure = structure;
      const xFmt = this.opts.xAxis === "step" ? fmtSteps : (v: number) => fmtDuration(v);
      const yFmt = this.yFormat;
      const opts: uPlot.Options = {
        ...this.size(),
        legend: { show: false },
        cursor: { points: { show: false }, drag: { x: true, y: false } },
        scales: { x: { time: false }, y: this.yRange ? { range: this.yRange } : {} },
        axes: [
          { values: (_u, vals) => vals.map((v) => (v === null ? "" : xFmt(v))), label: this.opts.xAxis === "step" ? "environment steps" : "wall time", labelSize: 20 },
          { values: (_u, vals) => vals.map((v) => (v === null ? "" : yFmt(v))), size: 56 },
        ],
        series,
        bands,
        hooks: {
          setCursor: [(u) => this.showReadout(u)],
          // Time from receiving the data to the finished canvas, for the draw-time figures.
          draw: [() => { probe.timings[`draw:${this.metric}`] = performance.now() - this.t0; }],
        },
      };
      this.plotEl.replaceChildren();
      this.u = new uPlot(opts, data as uPlot.AlignedData, this.plotEl);
    }
    probe.plots[this.metric] = this.u;
    this.meta = meta;
    this.drawLegend(policies.map((p) => ({ policy: p.policy, seeds: p.seeds.length })));

    probe.charts[this.metric] = {
      x,
      xAxis: this.opts.xAxis,
      series: meta.slice(1).map((m, i) => ({
        label: series[i + 1].label as string,
        policy: m.policy,
        seed: m.seed,
        kind: m.kind,
        y: data[i + 1],
      })),
      raw: lines.map((l) => ({ policy: l.policy, seed: l.seed, name: this.metric, points: l.xs.map((xv, i) => [xv, l.ys[i]] as [number, number]) })),
    };
    return performance.now() - t0;
  }

  private drawLegend(items: { policy: string; seeds: number }[]): void {
    this.legend.replaceChildren(
      ...items.map(({ policy, seeds }) => {
        const on = !this.hidden.has(policy);
        const key = h("button", { class: `key ${on ? "" : "off"}`, title: "show / hide", "data-policy": policy },
          h("span", { class: "swatch" }), `${policy}`, h("span", { class: "muted" }, ` ${seeds} seed${seeds === 1 ? "" : "s"}`));
        (key.querySelector(".swatch") as HTMLElement).style.background = this.colours.get(policy);
        key.addEventListener("click", () => {
          if (this.hidden.has(policy)) this.hidden.delete(policy);
          else this.hidden.add(policy);
          this.structure = "";
          this.update(this.series);
        });
        return key;
      }),
    );
  }

  private showReadout(u: uPlot): void {
    const i = u.cursor.idx;
    if (i === null || i === undefined) {
      this.readout.textContent = "\u00a0";
      return;
    }
    const xv = u.data[0][i];
    const parts: string[] = [];
    const seen = new Set<string>();
    // Per policy: the mean if there is one, else its single seed; nearest value at or before the cursor.
    for (let s = u.series.length - 1; s >= 1; s--) {
      const m = this.meta[s];
      if (!m || m.kind === "band" || seen.has(m.policy) || !u.series[s].show) continue;
      if (m.kind === "seed" && this.meta.some((o) => o.policy === m.policy && o.kind === "mean")) continue;
      const ys = u.data[s];
      let j = i;
      while (j >= 0 && (ys[j] === null || ys[j] === undefined)) j--;
      if (j < 0) continue;
      seen.add(m.policy);
      parts.unshift(`${m.policy}: ${this.yFormat(ys[j] as number)}`);
    }
    const xs = this.opts.xAxis === "step" ? `step ${fmtSteps(xv)}` : fmtDuration(xv);
    this.readout.textContent = `${xs} · ${parts.join(" · ")}`;
  }
}
