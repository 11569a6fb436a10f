// The paper-style result table (rows: test layout x pedestrians; column groups: policies; S C PC OC TO PSO),
// the paper's number beside ours where a cell matches, and the pedestrian sweep chart.
import uPlot from "uplot";
import type { LayoutFamily, ResultRow } from "./api";
import { PolicyColours } from "./curves";
import { kMetrics, layoutKey, paperMatches, PaperRow, paperRows } from "./paper";
import { probe } from "./probe";
import { h } from "./util";

const kLowSuccess = 90; // the paper highlights S below 90 %

function fmt(metric: string, v: number | undefined | null): string {
  if (v === undefined || v === null || !isFinite(v)) return "—";
  return metric === "PSO" ? v.toFixed(2) : v.toFixed(1);
}

function uniq<T>(xs: T[]): T[] {
  return [...new Set(xs)];
}

/** Policies in order of first appearance; cells keyed by layout/pedestrians. */
export function resultTable(rows: ResultRow[], experiment: string): HTMLElement {
  if (!rows.length) return h("p", { class: "muted" }, "No results yet: evaluation jobs have not finished.");
  const policies = uniq(rows.map((r) => r.policy));
  const cells = uniq(rows.map((r) => `${r.layout}\u0000${r.pedestrians}`)).map((k) => {
    const [layout, peds] = k.split("\u0000");
    return { layout, pedestrians: Number(peds) };
  });
  const find = (p: string, layout: string, n: number) =>
    rows.find((r) => r.policy === p && r.layout === layout && r.pedestrians === n);

  // A policy trained among other pedestrians than it is evaluated with says so in its header.
  const trainedUnder = (p: string) => rows.find((r) => r.policy === p && r.train_profile)?.train_profile ?? null;
  const head1 = h("tr", null, h("th", { rowspan: 2 }, "Test"), h("th", { rowspan: 2 }, "# ped."),
    ...policies.map((p) => {
      const t = trainedUnder(p);
      const evalProfile = rows.find((r) => r.policy === p)?.profile;
      return h("th", { colspan: kMetrics.length, class: "group", "data-train-profile": t ?? "" }, p,
        t && evalProfile && t !== evalProfile ? h("span", { class: "muted" }, ` (trained ${t})`) : null);
    }));
  const head2 = h("tr", null, ...policies.flatMap(() => kMetrics.map((m) => h("th", { class: "metric" }, m))));
  const body = h("tbody");
  let anyPaper = false;
  for (const c of cells) {
    const tr = h("tr", { "data-layout": c.layout, "data-pedestrians": c.pedestrians },
      h("th", { class: "rowhead" }, c.layout), h("td", { class: "peds" }, c.pedestrians));
    for (const p of policies) {
      const r = find(p, c.layout, c.pedestrians);
      const paper: PaperRow[] = r ? paperMatches(p, c.layout, c.pedestrians) : [];
      if (paper.length) anyPaper = true;
      for (const m of kMetrics) {
        // A cell whose evaluation jobs have not finished has null metrics (socnavd sends it with complete: false).
        const raw = r ? r[m] : undefined;
        const ours = typeof raw === "number" ? raw : undefined;
        const td = h("td", {
          class: `num ${m === "PSO" ? "group-end" : ""} ${r && r.complete === false ? "partial" : ""}`,
          "data-policy": p, "data-layout": c.layout, "data-pedestrians": c.pedestrians, "data-metric": m,
          "data-value": ours ?? "",
        });
        if (m === "S" && ours !== undefined && ours < kLowSuccess) td.classList.add("low");
        const ci = r ? (r[`${m}_ci`] as [number, number] | undefined) : undefined;
        const about = r ? `${r.episodes} episodes, ${r.runs} runs${r.seeds?.length ? `, seeds ${r.seeds.join(",")}` : ""}` +
          (r.redrawn ? `, ${r.redrawn} episodes drawn again (their first draw could not be set up)` : "") +
          (r.complete === false ? `; partial: ${r.jobs_done ?? "?"} of ${r.jobs_total ?? "?"} evaluation jobs done` : "") : "";
        td.append(h("span", { class: "ours", title: r ? `${m} ${fmt(m, ours)}${ci ? ` (95% CI ${fmt(m, ci[0])}–${fmt(m, ci[1])})` : ""}; ${about}` : null }, fmt(m, ours)));
        // Distinct paper values only (T1 on WALLS-H/6 is in Tables II and III with the same numbers).
        const seen = new Map<string, string[]>();
        for (const pr of paper) {
          const v = pr.values[m];
          if (v === undefined) continue;
          const s = fmt(m, v);
          seen.set(s, [...(seen.get(s) ?? []), pr.table]);
        }
        for (const [s, tables] of seen) {
          const v = Number(s);
          // With two distinct paper numbers for one cell, each says which table it comes from.
          const span = h("span", {
            class: `paper ${m === "S" && v < kLowSuccess ? "low" : ""}`,
            title: `paper, Table ${tables.join(" & ")}`,
          }, s, seen.size > 1 ? h("sup", null, tables.join(",")) : null);
          td.append(span);
          td.dataset.paper = (td.dataset.paper ? td.dataset.paper + " " : "") + s;
        }
        tr.append(td);
      }
    }
    body.append(tr);
  }
  const table = h("table", { class: "results", id: "results-table" }, h("thead", null, head1, head2), body);
  const profiles = uniq(rows.map((r) => r.profile ?? "paper"));
  const note = h("p", { class: "hint" },
    h("span", { class: "profile", id: "results-profile" }, `Pedestrians: ${profiles.join(", ")} profile. `),
    "S, C, PC, OC, TO in % of episodes, PSO in cm; ours pooled over runs and seeds. ",
    h("span", { class: "low-key" }, "orange"), ": S below 90 %, as in the paper. ",
    anyPaper ? h("span", null, h("span", { class: "paper-key" }, "grey"), ": the paper's number for the same policy, layout and pedestrian count.") : "No cell matches a row of the paper's tables.");
  return h("div", null, h("div", { class: "scroll-x" }, table), note, episodesList(rows, experiment));
}

const kFamilyStats: [keyof LayoutFamily["S"], string][] = [
  ["median", "median"], ["q25", "q25"], ["q75", "q75"], ["p10", "p10"], ["worst_decile_mean", "worst 10 % mean"],
  ["min", "min"], ["mean", "mean"],
];

/** S over the layouts of each procedural family (one row per policy, family and pedestrian count). */
export function familiesTable(families: LayoutFamily[]): HTMLElement {
  const head = h("tr", null, h("th", null, "Policy"), h("th", null, "Family"), h("th", null, "# ped."),
    h("th", null, "layouts"), ...kFamilyStats.map(([, label]) => h("th", { class: "metric" }, `S ${label}`)));
  const body = h("tbody", null, ...families.map((f) => h("tr",
    { "data-policy": f.policy, "data-family": f.family, "data-pedestrians": f.pedestrians },
    h("th", { class: "rowhead" }, f.policy), h("td", null, f.family), h("td", { class: "peds" }, f.pedestrians),
    h("td", { class: "num", "data-stat": "layouts" }, `${f.S.layouts} of ${f.cells}`),
    ...kFamilyStats.map(([k]) => h("td", { class: "num", "data-stat": k, "data-value": f.S[k] ?? "" }, fmt("S", f.S[k]))))));
  return h("div", { id: "families" },
    h("h3", null, "Procedural layout families"),
    h("div", { class: "scroll-x" }, h("table", { class: "results", id: "families-table" }, h("thead", null, head), body)),
    h("p", { class: "hint" }, "S in % over the family's layouts that have results (each layout's S pooled over runs and seeds)."));
}

function episodesList(rows: ResultRow[], experiment: string): HTMLElement {
  const withEp = rows.filter((r) => r.episodes_recorded && r.episodes_recorded.length);
  if (!withEp.length) return h("div");
  return h("details", { class: "episodes", open: true }, h("summary", null, `Recorded episodes (${withEp.reduce((a, r) => a + r.episodes_recorded!.length, 0)})`),
    h("ul", null, ...withEp.map((r) => h("li", null,
      h("span", { class: "muted" }, `${r.policy} · ${r.layout} · ${r.pedestrians} ped.: `),
      ...r.episodes_recorded!.flatMap((id, i) => [i ? ", " : "", h("a", { href: `#/episodes/${encodeURIComponent(id)}?exp=${encodeURIComponent(experiment)}`, class: "mono" }, id)])))));
}

/** Client-side CSV of the table (used when the daemon's text/csv answer is unavailable). */
export function resultsCsv(rows: ResultRow[]): string {
  const cols = ["policy", "layout", "pedestrians", "profile", "runs", "episodes", ...kMetrics,
    ...kMetrics.flatMap((m) => [`${m}_lo`, `${m}_hi`]), "paper_S"];
  const lines = [cols.join(",")];
  for (const r of rows) {
    const paper = paperMatches(r.policy, r.layout, r.pedestrians).map((p) => p.values.S).filter((v) => v !== undefined);
    const vals: (string | number)[] = [JSON.stringify(r.policy), r.layout, r.pedestrians, r.profile ?? "paper", r.runs, r.episodes,
      ...kMetrics.map((m) => r[m] as number),
      ...kMetrics.flatMap((m): (string | number)[] => {
        const ci = r[`${m}_ci`] as [number, number] | undefined;
        return ci ? [ci[0], ci[1]] : ["", ""];
      }),
      paper.join(" ")];
    lines.push(vals.join(","));
  }
  return lines.join("\n") + "\n";
}

/** Layouts with results at more than one pedestrian count. */
export function sweepLayouts(rows: ResultRow[]): string[] {
  const counts = new Map<string, Set<number>>();
  for (const r of rows) {
    if (typeof r.S !== "number") continue; // a cell still being evaluated
    if (!counts.has(r.layout)) counts.set(r.layout, new Set());
    counts.get(r.layout)!.add(r.pedestrians);
  }
  return [...counts].filter(([, s]) => s.size > 1).map(([l]) => l);
}

/** S against pedestrian count, a line per policy, the paper's matching rows dashed. */
export function sweepChart(rows: ResultRow[], layout: string, colours: PolicyColours): HTMLElement {
  const mine = rows.filter((r) => r.layout === layout);
  const policies = uniq(mine.map((r) => r.policy));
  const paper = new Map<string, PaperRow[]>();
  for (const p of policies) {
    // One paper table per policy: the one with the most pedestrian counts on this layout (Table IV's sweep).
    const all = [...new Set(mine.filter((r) => r.policy === p).map((r) => r.pedestrians))].flatMap((n) => paperMatches(p, layout, n));
    const byTable = new Map<string, PaperRow[]>();
    for (const pr of all) byTable.set(pr.table, [...(byTable.get(pr.table) ?? []), pr]);
    const best = [...byTable.values()].sort((a, b) => b.length - a.length)[0];
    if (best && best.length > 1) {
      // The whole sweep of that table for this policy, not only the counts we ran.
      const { table, policy } = best[0];
      paper.set(p, paperRows.filter((r) => r.table === table && r.policy === policy && layoutKey(r.test) === layoutKey(layout)));
    }
  }
  const xs = uniq([...mine.map((r) => r.pedestrians), ...[...paper.values()].flat().map((r) => r.pedestrians)]).sort((a, b) => a - b);
  const data: (number | null)[][] = [xs];
  const series: uPlot.Series[] = [{ label: "pedestrians" }];
  const probeSeries: { label: string; policy: string; seed: null; kind: "mean" | "paper"; y: (number | null)[] }[] = [];
  for (const p of policies) {
    const c = colours.get(p);
    const y = xs.map((n) => {
      const v = mine.find((r) => r.policy === p && r.pedestrians === n)?.S;
      return typeof v === "number" ? v : null;
    });
    data.push(y);
    series.push({ label: p, stroke: c, width: 2.5, spanGaps: true, points: { show: true, size: 7, fill: c } });
    probeSeries.push({ label: p, policy: p, seed: null, kind: "mean", y });
    const pr = paper.get(p);
    if (pr) {
      const py = xs.map((n) => pr.find((r) => r.pedestrians === n)?.values.S ?? null);
      data.push(py);
      series.push({ label: `${p} (paper, Table ${pr[0].table})`, stroke: c, width: 1.5, dash: [6, 4], spanGaps: true, points: { show: true, size: 5, stroke: c, fill: "#fff" } });
      probeSeries.push({ label: `${p} (paper)`, policy: p, seed: null, kind: "paper", y: py });
    }
  }
  const el = h("div", { class: "chart sweep", "data-layout": layout }, h("h3", null, `Success rate vs pedestrians on ${layout}`));
  const plot = h("div", { class: "plot" });
  el.append(plot);
  const opts: uPlot.Options = {
    width: 560, height: 280,
    legend: { show: true, live: false },
    scales: { x: { time: false, range: (_u, mn, mx) => [mn - 1, mx + 1] }, y: { range: [0, 100] } },
    axes: [{ label: "pedestrians", labelSize: 20, values: (_u, v) => v.map((x) => (Number.isInteger(x) ? String(x) : "")) },
      { label: "S (%)", labelSize: 20, size: 50 }],
    series,
  };
  // uPlot needs the element in the document to measure: draw on the next frame.
  requestAnimationFrame(() => {
    opts.width = Math.max(360, Math.min(640, el.clientWidth - 8));
    probe.plots[`sweep/${layout}`] = new uPlot(opts, data as uPlot.AlignedData, plot);
  });
  probe.charts[`sweep/${layout}`] = { x: xs, series: probeSeries };
  return el;
}
