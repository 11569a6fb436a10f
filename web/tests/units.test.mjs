// The dashboard's pure parts (curve shaping, the paper matching rule), compiled from src/ with esbuild and
// checked in node without a browser.
import assert from "node:assert/strict";
import { mkdtempSync, rmSync, readFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath, pathToFileURL } from "node:url";
import { after, before, describe, test } from "node:test";
import { build } from "esbuild";

const src = join(dirname(fileURLToPath(import.meta.url)), "..", "src");
let out, series, paper;

// Vite's "?raw" imports, for esbuild: the file's text as a string.
const raw = {
  name: "raw",
  setup(b) {
    b.onResolve({ filter: /\?raw$/ }, (a) => ({ path: join(a.resolveDir, a.path.replace(/\?raw$/, "")), namespace: "raw" }));
    b.onLoad({ filter: /.*/, namespace: "raw" }, (a) => ({ contents: `export default ${JSON.stringify(readFileSync(a.path, "utf8"))};`, loader: "js" }));
  },
};

before(async () => {
  out = mkdtempSync(join(tmpdir(), "socnav-web-units-"));
  await build({
    entryPoints: { series: join(src, "series.ts"), paper: join(src, "paper.ts") },
    outdir: out, bundle: true, format: "esm", platform: "node", outExtension: { ".js": ".mjs" }, plugins: [raw], logLevel: "silent",
  });
  series = await import(pathToFileURL(join(out, "series.mjs")).href);
  paper = await import(pathToFileURL(join(out, "paper.mjs")).href);
});
after(() => rmSync(out, { recursive: true, force: true }));

describe("curve shaping", () => {
  test("smoothing 0 is the identity; EMA is bias-corrected (first value kept)", () => {
    assert.deepEqual(series.smooth([1, 2, 3], 0), [1, 2, 3]);
    const s = series.smooth([4, 0, 0], 0.5);
    assert.equal(s[0], 4);
    assert.ok(Math.abs(s[1] - 4 / 3) < 1e-12); // (0.5*0.5*4... ) / (1 - 0.25)
  });

  test("place keeps each point at its own x; interp never extrapolates", () => {
    const grid = [0, 5, 10, 15, 20];
    assert.deepEqual(series.place([5, 15], [1, 3], grid), [null, 1, null, 3, null]);
    assert.deepEqual(series.interp([5, 15], [1, 3], grid), [null, 1, 2, 3, null]);
    assert.deepEqual(series.interp([10], [7], grid), [null, null, 7, null, null]);
  });

  test("mean and band across seeds skip missing values", () => {
    const { mean, lo, hi } = series.meanBand([[1, 2, null], [3, null, null]], 3, "minmax");
    assert.deepEqual(mean, [2, 2, null]);
    assert.deepEqual(lo, [1, 2, null]);
    assert.deepEqual(hi, [3, 2, null]);
    const sd = series.meanBand([[1], [3]], 1, "std");
    assert.ok(Math.abs(sd.hi[0] - (2 + Math.SQRT2)) < 1e-12);
  });

  test("seeds on different step grids share one x axis and a mean where both exist", () => {
    const a = series.toLine("T1", 1, [[10, 1, 100], [20, 2, 110], [30, 3, 120]], "step");
    const b = series.toLine("T1", 2, [[15, 10, 5], [25, 20, 6]], "step");
    const { x, policies } = series.shape([a, b], 0, "minmax");
    assert.deepEqual(x, [10, 15, 20, 25, 30]);
    const [p] = policies;
    assert.deepEqual(p.seeds[0].raw, [1, null, 2, null, 3]);
    assert.deepEqual(p.seeds[1].raw, [null, 10, null, 20, null]);
    assert.deepEqual(p.mean, [1, (1.5 + 10) / 2, (2 + 15) / 2, (2.5 + 20) / 2, 3]);
  });

  test("wall time: elapsed from the first point when given as epoch seconds; ties keep every point", () => {
    const l = series.toLine("T1", 1, [[1, 0, 1.7e9 + 5], [2, 1, 1.7e9 + 5], [3, 2, 1.7e9 + 9]], "wall");
    assert.equal(l.xs[0], 0);
    assert.ok(l.xs[1] > l.xs[0] && l.xs[1] < 1e-6);
    assert.equal(l.xs[2], 4);
    const grid = series.unionX([l]);
    assert.equal(series.place(l.xs, l.ys, grid).filter((v) => v !== null).length, 3);
  });
});

describe("paper matching", () => {
  test("the bundled paper table has every row of configs/paper/results.csv", () => {
    const csv = readFileSync(join(src, "..", "..", "configs", "paper", "results.csv"), "utf8").trim().split("\n");
    assert.equal(paper.paperRows.length, csv.length - 1);
  });

  test("policy names match with or without the PI_ prefix, and on their first word", () => {
    assert.equal(paper.policyKey("PI_T1"), paper.policyKey("T1"));
    assert.equal(paper.policyKey("ros-nav"), paper.policyKey("ROS-NAV"));
    assert.equal(paper.paperMatches("WALLS-B only", "WALLS-H", 6).map((r) => r.values.S).join(), "80");
    assert.equal(paper.paperMatches("REAL-MARKET", "REAL-HOME", 6)[0].policy, "PI_MESH-MARKET");
    assert.equal(paper.paperMatches("PIPELINE", "WALLS-H", 6).length, 0);
  });

  test("a cell in two tables gives both rows; a count the paper never ran gives none", () => {
    const rows = paper.paperMatches("T1", "WALLS-I", 4);
    assert.deepEqual(rows.map((r) => [r.table, r.values.S]), [["II", 93.5], ["IV", 98]]);
    assert.equal(paper.paperMatches("T2", "WALLS-I", 8).length, 0);
    assert.equal(paper.paperMatches("ROS-NAV", "WALLS-I", 16)[0].values.TO, 35);
  });
});
