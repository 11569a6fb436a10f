// What the dashboard exposes for end-to-end tests and for people poking at it in the console:
// window.socnav.charts[name] holds each chart's raw (unsmoothed) data, timings the draw times in ms.

export interface ChartProbe {
  /** x values of the chart, shared by every series. */
  x: number[];
  series: { label: string; policy: string; seed: number | null; kind: "seed" | "mean" | "band" | "paper"; y: (number | null)[] }[];
  /** The raw points per (policy, seed) before smoothing and alignment, as the API gave them. */
  raw?: { policy: string; seed: number; name: string; points: [number, number][] }[];
  xAxis?: string;
}

export interface Probe {
  route: string;
  charts: Record<string, ChartProbe>;
  /** The live uPlot instances by chart name: `plots[m].data` is exactly what the chart draws. */
  plots: Record<string, unknown>;
  timings: Record<string, number>;
  replay: { frame: number; frames: number; playing: boolean; outcome: string } | null;
}

declare global {
  interface Window {
    socnav: Probe;
  }
}

export const probe: Probe = { route: "", charts: {}, plots: {}, timings: {}, replay: null };
window.socnav = probe;
