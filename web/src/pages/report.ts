// Reproduction: the ledger of GET /v1/report (docs/reproduction-method.md): per pedestrian profile, the
// verdict of each of the paper's claims with the numbers that decided it, then every cell of the paper's
// tables beside ours with its verdict. The page draws what the daemon judged; it computes nothing itself.
import { getJson } from "../api";
import { PageContext, errorBox, h } from "../util";

type Interval = [number, number];

interface MetricCell {
  paper: number;
  paper_ci: Interval;
  verdict: "reproduced" | "better" | "worse" | "missing";
  mean?: number;
  ci?: Interval;
  seeds?: number;
  episodes?: number;
  per_seed?: number[];
}

interface LedgerRow {
  table: string;
  policy: string;
  trained_on: string;
  test: string;
  pedestrians: number;
  ours: { experiment: string; policy: string; layout: string; complete: boolean; jobs_done?: number; jobs_total?: number } | null;
  metrics: Record<string, MetricCell>;
}

interface Condition {
  text: string;
  result: "holds" | "fails" | "missing";
  numbers: string;
}

interface Claim {
  number: number;
  statement: string;
  paper: string;
  verdict: "holds" | "does not hold" | "not yet run";
  conditions: Condition[];
}

interface ProfileLedger {
  profile: string;
  cells: Record<string, number>;
  claims_summary: Record<string, number>;
  rows: LedgerRow[];
  claims: Claim[];
}

export interface Report {
  format: string;
  experiments: { id: string; name: string; source: string; table: string }[];
  profiles: ProfileLedger[];
}

const kMetricOrder = ["S", "C", "PC", "OC", "TO", "PSO"];

export function fmtMetric(metric: string, v: number): string {
  return v.toFixed(metric === "PSO" ? 2 : 1);
}

export function fmtInterval(metric: string, ci: Interval): string {
  return `[${fmtMetric(metric, ci[0])}, ${fmtMetric(metric, ci[1])}]`;
}

function tableTitle(t: string): string {
  return t === "circle" ? "Circle crossing" : `Table ${t}`;
}

function claimsTable(g: ProfileLedger): HTMLElement {
  const body = h("tbody");
  for (const c of g.claims) {
    const conditions = h("ul", { class: "conditions" },
      ...c.conditions.map((cd) => h("li", { "data-result": cd.result },
        h("span", { class: `verdict v-${cd.result}` }, cd.result === "missing" ? "not yet run" : cd.result), " ",
        cd.text, h("div", { class: "muted small" }, cd.numbers))));
    body.append(h("tr", { "data-claim": c.number, "data-verdict": c.verdict },
      h("td", { class: "num" }, c.number),
      h("td", null, h("div", null, c.statement), h("div", { class: "muted small" }, `Paper: ${c.paper}`), conditions),
      h("td", null, h("span", { class: `verdict v-${c.verdict.replace(/ /g, "-")}` }, c.verdict))));
  }
  return h("table", { class: "list ledger-claims" },
    h("thead", null, h("tr", null, h("th", null, "#"), h("th", null, "claim and its test"), h("th", null, "verdict"))), body);
}

function cellsTable(rows: LedgerRow[]): HTMLElement {
  const body = h("tbody");
  for (const r of rows) {
    const metrics = kMetricOrder.filter((m) => r.metrics[m]);
    metrics.forEach((m, i) => {
      const c = r.metrics[m];
      const first = i === 0;
      const ours = c.verdict === "missing" || c.mean === undefined || !c.ci ? "—"
        : `${fmtMetric(m, c.mean)} ${fmtInterval(m, c.ci)}`;
      const perSeed = c.per_seed && c.per_seed.length > 1 ? c.per_seed.map((v) => fmtMetric(m, v)).join(" / ") : "";
      const who = first
        ? [h("div", null, r.policy),
           r.ours ? h("div", { class: "muted small" }, `${r.ours.policy} · ${r.ours.experiment}` +
             (r.ours.complete ? "" : ` · partial: ${r.ours.jobs_done ?? "?"} of ${r.ours.jobs_total ?? "?"} jobs`)) : null]
        : [];
      body.append(h("tr", {
        class: first ? "row-start" : "",
        "data-table": r.table, "data-policy": r.policy, "data-test": r.test, "data-pedestrians": r.pedestrians,
        "data-metric": m, "data-verdict": c.verdict,
      },
      h("td", null, ...who),
      h("td", null, first ? r.trained_on : ""),
      h("td", null, first ? r.test : ""),
      h("td", { class: "num" }, first ? r.pedestrians : ""),
      h("td", null, m),
      h("td", { class: "num paper" }, `${fmtMetric(m, c.paper)} ${fmtInterval(m, c.paper_ci)}`),
      h("td", { class: "num ours", title: perSeed ? `per seed: ${perSeed}` : null }, ours),
      h("td", { class: "num" }, c.seeds ?? "—"),
      h("td", { class: "num" }, c.episodes ?? "—"),
      h("td", null, h("span", { class: `verdict v-${c.verdict}` }, c.verdict))));
    });
  }
  return h("table", { class: "list ledger-cells" },
    h("thead", null, h("tr", null, ...["paper policy (ours)", "trained on", "test", "peds", "metric",
      "paper [95 % at 300 ep.]", "ours [95 %]", "seeds", "episodes", "verdict"].map((t) => h("th", null, t)))), body);
}

function profileSection(g: ProfileLedger, showMissing: boolean): HTMLElement {
  const sec = h("section", { class: "ledger", "data-profile": g.profile, id: `profile-${g.profile.replace(/[^a-z0-9]+/gi, "-")}` });
  const c = g.cells;
  const k = g.claims_summary;
  sec.append(
    h("h2", null, `Pedestrian profile: ${g.profile}`),
    h("p", { class: "summary" },
      `Cells: ${c.reproduced ?? 0} reproduced, ${c.better ?? 0} better, ${c.worse ?? 0} worse, ${c.missing ?? 0} missing. ` +
      `Claims: ${k.holds ?? 0} hold, ${k["does not hold"] ?? 0} do not hold, ${k["not yet run"] ?? 0} not yet run.`),
    h("h3", null, "Claims"), claimsTable(g));
  const rows = g.rows.filter((r) => showMissing || r.ours);
  const tables = [...new Set(rows.map((r) => r.table))];
  for (const t of tables) {
    sec.append(h("h3", null, tableTitle(t)), cellsTable(rows.filter((r) => r.table === t)));
  }
  if (!rows.length) sec.append(h("p", { class: "muted" }, "No cell of the paper's tables was measured under this profile."));
  return sec;
}

export async function renderReport(root: HTMLElement, ctx: PageContext): Promise<void> {
  const query = new URLSearchParams(location.hash.split("?")[1] ?? "");
  const ids = query.get("experiments") ?? "";
  const path = `/v1/report${ids ? `?experiments=${encodeURIComponent(ids)}` : ""}`;
  const md = `/v1/report?format=markdown${ids ? `&experiments=${encodeURIComponent(ids)}` : ""}`;
  root.append(h("div", { class: "page-head" }, h("h1", null, "Reproduction"),
    h("a", { href: md, id: "report-markdown", target: "_blank" }, "Markdown")));
  let rep: Report;
  try {
    rep = await getJson<Report>(path);
  } catch (e) {
    root.append(errorBox(e));
    return;
  }
  if (!ctx.alive) return;
  root.append(h("p", { class: "muted" },
    "Every cell of the paper's tables beside ours and a verdict per claim, judged by the daemon " +
    "(docs/reproduction-method.md): reproduced when our 95 % interval overlaps the paper's own interval at " +
    "300 episodes; S higher is better, C, PC, OC, TO and PSO lower."));
  const sources = h("tbody");
  for (const e of rep.experiments) {
    sources.append(h("tr", { "data-experiment": e.id },
      h("td", null, h("a", { href: `#/experiments/${encodeURIComponent(e.id)}` }, e.id)),
      h("td", null, e.name), h("td", null, e.table || "—")));
  }
  root.append(h("h2", null, "Sources"), rep.experiments.length
    ? h("table", { class: "list", id: "report-sources" },
        h("thead", null, h("tr", null, h("th", null, "experiment"), h("th", null, "name"), h("th", null, "table"))), sources)
    : h("p", { class: "muted" }, "No experiment yet: every cell is missing and every claim not yet run."));
  for (const g of rep.profiles) root.append(profileSection(g, g.profile === "paper"));
  document.body.dataset.ready = "report";
}
