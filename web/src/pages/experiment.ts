// One experiment: training curves, the paper-style result table, the pedestrian sweep, and the jobs.
import { api, ApiError, Curves, Experiment, Job, JobDetail, Results } from "../api";
import { CurveChart, CurveOptions, PolicyColours } from "../curves";
import { probe } from "../probe";
import { familiesTable, resultTable, resultsCsv, sweepChart, sweepLayouts } from "../results";
import type { BandMode, XAxis } from "../series";
import {
  PageContext, clear, download, errorBox, fmtDate, fmtDuration, h, pollInterval, progressBar, statusBadge,
} from "../util";

const kLive = new Set(["queued", "running"]);
const kExtraMetrics = ["eval/return", "loss/critic", "loss/actor", "alpha"];

function pct(v: number): string {
  return `${(v * 100).toFixed(0)}%`;
}

export async function renderExperiment(root: HTMLElement, ctx: PageContext, id: string): Promise<void> {
  const t0 = performance.now();
  let exp: Experiment;
  try {
    exp = await api.experiment(id);
  } catch (e) {
    root.append(h("p", { class: "crumbs" }, h("a", { href: "#/" }, "Experiments")), errorBox(e));
    return;
  }
  if (!ctx.alive) return;

  // ---- header
  const head = h("div", { class: "exp-head" });
  const drawHead = () => {
    const cancel = kLive.has(exp.status)
      ? h("button", {
          class: "danger",
          onclick: async () => {
            if (!confirm(`Cancel ${exp.name || exp.id}?`)) return;
            try {
              let e;
              try {
                e = await api.cancel(exp.id);
              } catch (err) {
                // A daemon with a token configured answers 401: ask for it once, keep it for this browser.
                if (!(err instanceof ApiError && err.status === 401)) throw err;
                const token = prompt("This daemon needs its bearer token for changes:");
                if (!token) throw err;
                localStorage.setItem("socnav.token", token);
                e = await api.cancel(exp.id);
              }
              if (e) exp = { ...exp, ...e };
              drawHead();
            } catch (err) {
              head.append(errorBox(err));
            }
          },
        }, "Cancel")
      : null;
    head.replaceChildren(
      h("div", { class: "page-head" }, h("h1", null, exp.name || exp.id), statusBadge(exp.status), cancel),
      h("div", { class: "exp-meta" },
        h("span", { class: "mono" }, exp.id), h("span", null, `created ${fmtDate(exp.created_at)}`),
        h("span", { class: "w-progress" }, progressBar(exp.progress, exp.status)),
        kLive.has(exp.status) ? h("span", { class: "eta" }, `ETA ${fmtDuration(exp.eta_seconds)}`) : null),
    );
  };
  drawHead();
  root.append(h("p", { class: "crumbs" }, h("a", { href: "#/" }, "Experiments"), " / ", exp.id), head);
  if (exp.spec) {
    root.append(h("details", { class: "spec" }, h("summary", null, "Spec"), h("pre", null, JSON.stringify(exp.spec, null, 2))));
  }

  // ---- curves
  const colours = new PolicyColours();
  const opts: CurveOptions = { smoothing: 0, xAxis: "step", band: "minmax", showSeeds: true };
  const xSel = h("select", { id: "x-axis" }, h("option", { value: "step" }, "environment steps"), h("option", { value: "wall" }, "wall time"));
  const smoothIn = h("input", { type: "range", id: "smoothing", min: 0, max: 0.99, step: 0.01, value: 0 });
  const smoothOut = h("span", { class: "mono small" }, "0.00");
  const bandSel = h("select", { id: "band" }, h("option", { value: "minmax" }, "min–max"), h("option", { value: "std" }, "±1 sd"), h("option", { value: "none" }, "none"));
  const seedsIn = h("input", { type: "checkbox", id: "show-seeds", checked: true });
  const extraSel = h("select", { id: "extra-metric" }, ...kExtraMetrics.map((m) => h("option", { value: m }, m)));
  const charts = [
    new CurveChart("train/return", "Average return (training episodes)", colours, opts),
    new CurveChart("eval/success_rate", "Success rate (interleaved evaluation)", colours, opts, pct, [0, 1]),
  ];
  let extra = new CurveChart(kExtraMetrics[0], kExtraMetrics[0], colours, opts);
  const chartsEl = h("div", { class: "charts" }, ...charts.map((c) => c.el), extra.el);
  const curvesStatus = h("span", { class: "muted small" });
  root.append(
    h("section", { id: "curves" },
      h("h2", null, "Training curves ", curvesStatus),
      h("div", { class: "controls" },
        h("label", null, "x: ", xSel),
        h("label", null, "smoothing ", smoothIn, " ", smoothOut),
        h("label", null, "band across seeds: ", bandSel),
        h("label", null, seedsIn, " seeds"),
        h("label", null, "third chart: ", extraSel)),
      chartsEl));
  ctx.onDispose(() => [...charts, extra].forEach((c) => c.destroy()));

  let curves: Curves | null = null;
  const drawCurves = () => {
    if (!curves) return;
    const t = performance.now();
    for (const c of [...charts, extra]) c.update(curves.series);
    probe.timings.curves = performance.now() - t;
    const n = curves.series.length;
    const pts = curves.series.reduce((a, s) => a + s.points.length, 0);
    curvesStatus.textContent = `${n} series, ${pts} points · drawn in ${probe.timings.curves.toFixed(0)} ms`;
  };
  const restyle = () => {
    opts.xAxis = xSel.value as XAxis;
    opts.smoothing = Number(smoothIn.value);
    opts.band = bandSel.value as BandMode;
    opts.showSeeds = seedsIn.checked;
    smoothOut.textContent = opts.smoothing.toFixed(2);
    for (const c of [...charts, extra]) c.setOptions({ ...opts });
    if (curves) drawCurves();
  };
  for (const el of [xSel, bandSel, seedsIn]) el.addEventListener("change", restyle);
  smoothIn.addEventListener("input", restyle);
  extraSel.addEventListener("change", () => {
    const next = new CurveChart(extraSel.value, extraSel.value, colours, { ...opts });
    extra.el.replaceWith(next.el);
    extra.destroy();
    extra = next;
    if (curves) drawCurves();
  });

  // ---- results
  const resultsBody = h("div", null, h("p", { class: "muted" }, "Loading…"));
  const sweepEl = h("section", { id: "sweep", hidden: true });
  const csvBtn = h("button", { id: "csv" }, "Download CSV");
  // The verdicts against the paper's tables and claims for this experiment alone (pages/report.ts).
  const ledger = h("a", { id: "ledger-link", class: "small", href: `#/report?experiments=${encodeURIComponent(exp.id)}` },
    "judged against the paper");
  root.append(h("section", { id: "results" }, h("h2", null, "Results ", csvBtn, " ", ledger), resultsBody), sweepEl);
  let results: Results | null = null;
  let resultsKey = "";
  const drawResults = () => {
    if (!results) return;
    const k = JSON.stringify([results.rows, results.families ?? []]);
    if (k === resultsKey) return;
    resultsKey = k;
    resultsBody.replaceChildren(resultTable(results.rows, exp.id));
    if (results.families?.length) resultsBody.append(familiesTable(results.families));
    const sweeps = sweepLayouts(results.rows);
    sweepEl.hidden = !sweeps.length;
    sweepEl.replaceChildren(h("h2", null, "Pedestrian sweep"), ...sweeps.map((l) => sweepChart(results!.rows, l, colours)));
  };
  csvBtn.addEventListener("click", async () => {
    let text: string;
    try {
      text = await api.resultsCsv(exp.id);
      if (text.trimStart().startsWith("{")) throw new Error("not CSV");
    } catch {
      text = resultsCsv(results?.rows ?? []);
    }
    download(`${exp.id}-results.csv`, text);
  });

  // ---- jobs
  const jobsBody = h("tbody");
  const jobDetail = h("div", { id: "job-detail" });
  const stateSel = h("select", { id: "job-state" }, h("option", { value: "" }, "all states"),
    ...["running", "queued", "pending", "failed", "succeeded", "cancelled"].map((s) => h("option", { value: s }, s)));
  const jobsNote = h("span", { class: "muted small" });
  const kJobRows = 40;
  let allJobs = false;
  root.append(h("section", { id: "jobs" }, h("h2", null, "Jobs ", jobsNote),
    h("div", { class: "controls" }, h("label", null, "show ", stateSel)),
    h("table", { class: "list jobs" },
      h("thead", null, h("tr", null, ...["Job", "Kind", "Policy", "Seed", "Layout", "Ped.", "State", "Attempts", "Progress", "Message"].map((t) => h("th", null, t)))),
      jobsBody),
    jobDetail));
  stateSel.addEventListener("change", () => drawJobs());
  let openJob: string | null = null;
  const drawJobs = () => {
    clear(jobsBody);
    const jobs: Job[] = exp.jobs ?? [];
    const counts = new Map<string, number>();
    for (const j of jobs) counts.set(j.state, (counts.get(j.state) ?? 0) + 1);
    jobsNote.textContent = [...counts].map(([s, n]) => `${n} ${s}`).join(" · ");
    const shown = jobs.filter((j) => !stateSel.value || j.state === stateSel.value);
    if (!shown.length) jobsBody.append(h("tr", null, h("td", { colspan: 10, class: "muted" }, "No jobs.")));
    for (const j of allJobs ? shown : shown.slice(0, kJobRows)) {
      const tr = h("tr", { class: `clickable ${openJob === j.id ? "open" : ""}`, "data-job": j.id, "data-state": j.state },
        h("td", { class: "mono" }, j.id), h("td", null, j.kind), h("td", null, j.policy),
        h("td", null, j.seed ?? ""), h("td", null, j.layout ?? ""), h("td", null, j.pedestrians ?? ""),
        h("td", null, statusBadge(j.state)), h("td", null, j.attempts), h("td", null, progressBar(j.progress, j.state)),
        h("td", { class: "message small", title: j.message ?? "" }, j.message ?? ""));
      tr.addEventListener("click", () => showJob(j.id));
      jobsBody.append(tr);
    }
    if (!allJobs && shown.length > kJobRows) {
      const btn = h("button", { class: "small-btn" }, `show all ${shown.length} jobs`);
      btn.addEventListener("click", (ev) => {
        ev.stopPropagation();
        allJobs = true;
        drawJobs();
      });
      jobsBody.append(h("tr", null, h("td", { colspan: 10 }, btn)));
    }
  };
  const showJob = async (jid: string) => {
    openJob = jid;
    drawJobs();
    jobDetail.replaceChildren(h("p", { class: "muted" }, `Loading ${jid}…`));
    await refreshJob();
  };
  const refreshJob = async () => {
    if (!openJob) return;
    const jid = openJob;
    let j: JobDetail;
    let log = "";
    try {
      j = await api.job(jid);
      log = await api.jobLog(jid).catch((e) => `(log unavailable: ${e.message})`);
    } catch (e) {
      jobDetail.replaceChildren(errorBox(e));
      return;
    }
    if (openJob !== jid || !ctx.alive) return;
    const pre = h("pre", { class: "log", id: "job-log" }, log || "(empty log)");
    jobDetail.replaceChildren(...([
      h("h3", null, `${j.id} · ${j.kind} · ${j.policy}`, " ", statusBadge(j.state),
        h("button", { class: "small-btn", onclick: () => { openJob = null; jobDetail.replaceChildren(); drawJobs(); } }, "close")),
      h("p", { class: "small" }, `attempts ${j.attempts}${j.failures ? ` (${j.failures} lost)` : ""} · started ${fmtDate(j.started_at)} · finished ${fmtDate(j.finished_at)}` +
        (j.depends_on?.length ? ` · after ${j.depends_on.join(", ")}` : "")),
      j.error ? h("div", { class: "error" }, j.error) : null,
      j.artifacts?.length ? h("p", { class: "small" }, "artifacts: ",
        ...j.artifacts.flatMap((a, i) => [i ? ", " : "", h("a", { href: a.url }, a.name), ` (${a.bytes} B)`])) : null,
      pre,
    ].filter((x) => x !== null) as HTMLElement[]));
    pre.scrollTop = pre.scrollHeight;
  };
  drawJobs();

  // ---- data
  const loadCurves = async () => {
    curves = await api.curves(exp.id);
    if (ctx.alive) drawCurves();
  };
  const loadResults = async () => {
    results = await api.results(exp.id);
    if (ctx.alive) drawResults();
  };
  await Promise.all([
    loadCurves().catch((e) => chartsEl.prepend(errorBox(e))),
    loadResults().catch((e) => resultsBody.replaceChildren(errorBox(e))),
  ]);
  probe.timings.experimentPage = performance.now() - t0;
  document.body.dataset.ready = "experiment";

  // ---- live: refresh while the experiment runs; the tick that sees it finish refreshes once more and stops
  if (kLive.has(exp.status)) {
    ctx.every(pollInterval(), async () => {
      exp = await api.experiment(exp.id);
      if (!ctx.alive) return false;
      drawHead();
      drawJobs();
      await Promise.all([loadCurves(), loadResults(), refreshJob()]);
      return kLive.has(exp.status);
    });
  }
}
