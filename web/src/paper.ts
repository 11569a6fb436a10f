// The paper's published result tables (configs/paper/results.csv, bundled at build time) and the rule that
// matches one of our result cells to the paper's rows.
import csv from "../../configs/paper/results.csv?raw";

export const kMetrics = ["S", "C", "PC", "OC", "TO", "PSO"] as const;
export type Metric = (typeof kMetrics)[number];

export interface PaperRow {
  table: string;
  policy: string;
  trained_on: string;
  test: string;
  pedestrians: number;
  values: Partial<Record<Metric, number>>;
}

function parse(text: string): PaperRow[] {
  const lines = text.trim().split(/\r?\n/);
  const head = lines[0].split(",");
  const col = (name: string) => head.indexOf(name);
  return lines.slice(1).map((line) => {
    const f = line.split(",");
    const values: Partial<Record<Metric, number>> = {};
    for (const m of kMetrics) {
      const v = f[col(m)];
      if (v !== undefined && v !== "") values[m] = Number(v);
    }
    return {
      table: f[col("table")],
      policy: f[col("policy")],
      trained_on: f[col("trained_on")],
      test: f[col("test")],
      pedestrians: Number(f[col("pedestrians")]),
      values,
    };
  });
}

export const paperRows: PaperRow[] = parse(csv);

/**
 * "PI_T1", "Pi T1", "t1" -> "T1"; "ROS-NAV", "ros nav" -> "ROSNAV". The paper's MESH-MARKET / MESH-HOME
 * (3D scans) are our REAL-MARKET / REAL-HOME floor plans, so both spellings share a key.
 */
export function policyKey(name: string): string {
  return layoutKey(name.toUpperCase().replace(/^(PI|\u03a0)[\s_-]+/u, ""));
}

export function layoutKey(name: string): string {
  return name.toUpperCase().replace(/[^A-Z0-9]/g, "").replace(/^MESH(MARKET|HOME)$/, "REAL$1");
}

/**
 * The paper's rows for our cell (policy, layout, pedestrians). A policy matches on its normalised name, or
 * on its first word ("WALLS-B only" ~ "PI_WALLS-B"). Several tables can hold the same cell (T1 on WALLS-I
 * with 4 pedestrians is in Tables II and IV, with different numbers): all are returned, in table order.
 */
export function paperMatches(policy: string, layout: string, pedestrians: number): PaperRow[] {
  const keys = new Set([policyKey(policy), policyKey(policy.trim().split(/\s+/)[0] ?? "")]);
  keys.delete("");
  const lk = layoutKey(layout);
  return paperRows.filter(
    (r) => keys.has(policyKey(r.policy)) && layoutKey(r.test) === lk && r.pedestrians === pedestrians,
  );
}
