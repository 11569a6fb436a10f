// The dashboard in headless Chromium against the REAL daemon: socnavd is started on a free loopback port
// with a temporary data folder, a tiny experiment (tests/e2e-experiment.json: two T1 seeds of a few
// thousand steps and ROS-NAV, evaluated on a couple of cells) is submitted through the API and run to the
// end by the daemon's own workers, then the pages are checked against what the API stores.
//
// Finds the daemon at $SOCNAVD or <repo>/build/server/socnavd, and skips (saying so) only when it is absent.
// $SOCNAV_E2E_SPEC replaces the experiment spec; $SOCNAV_E2E_TIMEOUT_S (default 900) bounds the wait.
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import { existsSync, mkdtempSync, readFileSync, rmSync, writeFileSync, mkdirSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";
import { after, before, describe, test } from "node:test";
import { kArtifacts, kChromium, launch, shot } from "./lib/browser.mjs";
import { api, checkCurves, checkGeneratedLayouts, checkJobs, checkLayouts, checkList, checkReplay, checkReport, checkResults } from "./lib/checks.mjs";

const here = dirname(fileURLToPath(import.meta.url));
const repo = resolve(here, "..", "..");
const daemon = process.env.SOCNAVD ? resolve(process.env.SOCNAVD) : join(repo, "build", "server", "socnavd");
const dist = join(repo, "web", "dist");
const specPath = process.env.SOCNAV_E2E_SPEC ? resolve(process.env.SOCNAV_E2E_SPEC) : join(here, "e2e-experiment.json");
const timeoutS = Number(process.env.SOCNAV_E2E_TIMEOUT_S ?? 900);

const skip = !existsSync(daemon)
  ? `socnavd not found at ${daemon} (build it with cmake, or set SOCNAVD): the real-daemon checks are skipped`
  : !existsSync(kChromium) ? `no Chromium at ${kChromium}`
  : !existsSync(join(dist, "index.html")) ? "web/dist is not built: run npm run build" : false;

if (skip) console.log(`# SKIP dashboard.socnavd: ${skip}`);

/** Starts socnavd on a free loopback port; resolves with its URL once it says it listens. */
function startDaemon(dataDir) {
  const args = ["--listen", "127.0.0.1:0", "--data", dataDir, "--static", dist, "--quiet"];
  if (process.env.SOCNAV_E2E_MAX_PARALLEL) args.push("--max-parallel", process.env.SOCNAV_E2E_MAX_PARALLEL);
  const proc = spawn(daemon, args, { stdio: ["ignore", "pipe", "pipe"], env: { ...process.env, SOCNAV_TOKEN: "" } });
  let out = "";
  const url = new Promise((resolveUrl, reject) => {
    const timer = setTimeout(() => reject(new Error(`socnavd did not start in 60 s:\n${out}`)), 60000);
    const onData = (d) => {
      out += d;
      const m = /listening on (http:\/\/[^\s),]+)/.exec(out);
      if (m) {
        clearTimeout(timer);
        resolveUrl(m[1]);
      }
    };
    proc.stdout.on("data", onData);
    proc.stderr.on("data", onData);
    proc.on("exit", (code) => {
      clearTimeout(timer);
      reject(new Error(`socnavd exited with ${code}:\n${out}`));
    });
  });
  return { proc, url, log: () => out };
}

async function stopDaemon(proc) {
  if (!proc || proc.exitCode !== null) return;
  const done = new Promise((r) => proc.once("exit", r));
  proc.kill("SIGTERM");
  const t = setTimeout(() => proc.kill("SIGKILL"), 20000);
  await done;
  clearTimeout(t);
}

describe("dashboard against the real socnavd", { skip }, () => {
  let dataDir, d, base, browser, page, exp, liveStart;

  before(async () => {
    dataDir = mkdtempSync(join(tmpdir(), "socnav-e2e-data-"));
    d = startDaemon(dataDir);
    base = await d.url;
    const health = await api(base, "/healthz");
    assert.equal(health.status, "ok");

    const spec = JSON.parse(readFileSync(specPath, "utf8"));
    const submit = (s, key) => fetch(`${base}/v1/experiments`, {
      method: "POST",
      headers: { "Content-Type": "application/json", Accept: "application/json", "Idempotency-Key": key },
      body: JSON.stringify(s),
    });
    let res = await submit(spec, "web-e2e-1");
    let body = await res.text();
    if (res.status === 422) {
      // A daemon whose build has no such baseline yet: run the experiment without those policies.
      const bad = new Set((JSON.parse(body).errors ?? [])
        .map((e) => /^policies\[(\d+)\]\.baseline$/.exec(e.field)?.[1]).filter((i) => i !== undefined).map(Number));
      if (bad.size) {
        console.log(`# daemon refused baselines ${[...bad].map((i) => spec.policies[i].baseline).join(", ")}: submitting without them`);
        spec.policies = spec.policies.filter((_, i) => !bad.has(i));
        res = await submit(spec, "web-e2e-2");
        body = await res.text();
      }
    }
    assert.ok(res.status === 201 || res.status === 200, `submit: HTTP ${res.status} ${body}`);
    exp = JSON.parse(body);

    // Open the experiment's page at once: it must follow the run live, without a reload.
    browser = await launch();
    page = browser.page;
    await page.goto(`${base}/?poll=500#/experiments/${exp.id}`);
    await page.waitForSelector("body[data-ready=experiment]");
    liveStart = await page.locator(".exp-head .badge").first().innerText();

    // Wait for the daemon's workers to finish it.
    const deadline = Date.now() + timeoutS * 1000;
    let last = "";
    for (;;) {
      exp = await api(base, `/v1/experiments/${exp.id}`);
      const states = exp.jobs.map((j) => `${j.id}:${j.kind}:${j.state}`).join(" ");
      if (states !== last) {
        console.log(`# ${exp.id} ${exp.status} ${(exp.progress * 100).toFixed(0)}% ${states}`);
        last = states;
      }
      if (!["queued", "running"].includes(exp.status)) break;
      if (Date.now() > deadline) throw new Error(`${exp.id} not finished after ${timeoutS} s: ${states}`);
      await new Promise((r) => setTimeout(r, 1000));
    }
    if (exp.status !== "succeeded") {
      const failed = exp.jobs.filter((j) => j.state === "failed");
      const logs = await Promise.all(failed.slice(0, 3).map((j) => api(base, `/v1/jobs/${j.id}/log`, "text/plain").catch((e) => String(e))));
      throw new Error(`${exp.id} ended ${exp.status}; failed jobs:\n` + failed.map((j, i) => `${j.id} (${j.kind} ${j.policy}):\n${logs[i] ?? ""}`).join("\n"));
    }
  });

  after(async () => {
    await browser?.close();
    await stopDaemon(d?.proc);
    if (d) {
      mkdirSync(kArtifacts, { recursive: true });
      writeFileSync(join(kArtifacts, "socnavd.log"), d.log());
    }
    if (dataDir) rmSync(dataDir, { recursive: true, force: true });
  });

  test("the experiment page opened at submission follows the run to its end", async () => {
    console.log(`# page opened while the experiment was ${liveStart}`);
    await page.waitForFunction(() => document.querySelector(".exp-head .badge")?.textContent === "succeeded", null, { timeout: 15000 });
    const curves = await api(base, `/v1/experiments/${exp.id}/curves`);
    const stored = curves.series.filter((s) => s.name === "train/return").reduce((a, s) => a + s.points.length, 0);
    await page.waitForFunction((n) => (window.socnav.charts["train/return"]?.raw ?? []).reduce((a, r) => a + r.points.length, 0) === n, stored, { timeout: 15000 });
    const { rows } = await api(base, `/v1/experiments/${exp.id}/results`);
    // The live page's table reaches the final numbers too.
    const want = rows.map((r) => [r.policy, r.layout, String(r.pedestrians), r.S === null ? "" : String(r.S)]);
    await page.waitForFunction((w) => w.every(([p, l, n, v]) => {
      const td = [...document.querySelectorAll('#results-table td[data-metric="S"]')]
        .find((c) => c.dataset.policy === p && c.dataset.layout === l && c.dataset.pedestrians === n);
      return td && td.dataset.value === v;
    }), want, { timeout: 15000 });
    await shot(page, "socnavd-live-end");
  });

  test("experiments list shows the finished experiment", async () => {
    await checkList(page, base, exp.id, "socnavd");
    assert.equal(await page.locator(`tr[data-id="${exp.id}"]`).getAttribute("data-status"), "succeeded");
  });

  test("curves carry every stored point", async () => {
    const n = await checkCurves(page, base, exp.id, "socnavd");
    console.log(`# compared ${n} stored curve points with the chart data`);
  });

  test("result table holds the stored numbers", async () => {
    const { rows, families } = await checkResults(page, base, exp.id, "socnavd");
    console.log(`# ${rows.length} result rows checked`);
    // The spec evaluates two procedural test layouts: one family per policy (T1 pooled over its seeds).
    assert.deepEqual(families.map((f) => [f.policy, f.family, f.cells]).sort(),
      [["ROS-NAV", "PROC-TEST", 2], ["T1", "PROC-TEST", 2]]);
  });

  test("jobs show state and log", async () => {
    await checkJobs(page, base, exp.id);
    await shot(page, "socnavd-jobs");
  });

  test("replay of a recorded episode advances frames", async () => {
    const { rows } = await api(base, `/v1/experiments/${exp.id}/results`);
    const id = rows.flatMap((r) => r.episodes_recorded ?? [])[0];
    assert.ok(id, "the experiment recorded an episode");
    const ep = await checkReplay(page, base, id, "socnavd");
    console.log(`# replayed ${id}: ${ep.layout}, ${ep.frames.length} frames, ${ep.outcome}`);
  });

  test("layout gallery draws every layout the daemon has", async () => {
    const n = await checkLayouts(page, base, "socnavd");
    assert.ok(n >= 1, "the daemon serves layouts");
  });

  test("layout gallery shows generated samples: procedural layouts, apartments and apartments of rooms", async () => {
    const names = await checkGeneratedLayouts(page, base, ["PROC-1", "PROC-2", "PROC-3", "PROC-4", "FLAT-1", "FLAT-2", "FLAT-3", "FLAT-4", "ROOMS-1", "ROOMS-2"]);
    const text = await page.locator("#generated-gallery").innerText();
    assert.match(text, /Procedural flat layout/, "the apartments say what they are");
    assert.match(text, /Procedural rooms layout/, "so do the apartments of rooms");
    console.log(`# generated samples drawn: ${names.join(", ")}`);
    await shot(page, "socnavd-generated-layouts");
  });

  test("reproduction page: the finished ROS-NAV cells judged against the paper, the rest missing", async () => {
    const { cells } = await checkReport(page, base, "socnavd");
    // The e2e spec evaluates ROS-NAV on WALLS-I with 4 pedestrians: Tables II and IV have that cell.
    const ros = cells.filter((c) => c.profile === "paper" && c.policy === "ROS-NAV" && c.test === "WALLS-I" && c.pedestrians === 4);
    assert.equal(ros.length, 12);
    assert.ok(ros.every((c) => ["reproduced", "better", "worse"].includes(c.verdict)), JSON.stringify(ros));
    // Its T1 trained on WALLS-A alone is not the paper's PI_T1 (trained on A+B+F): those cells stay missing.
    assert.ok(cells.filter((c) => c.policy === "PI_T1").every((c) => c.verdict === "missing"));
    // The experiment page links to the ledger of that experiment alone.
    await page.goto(`${base}/?r=ledger#/experiments/${exp.id}`);
    await page.waitForSelector("body[data-ready=experiment]");
    await page.locator("#ledger-link").click();
    await page.waitForSelector("body[data-ready=report]");
    assert.deepEqual(await page.$$eval("#report-sources tr[data-experiment]", (trs) => trs.map((t) => t.dataset.experiment)), [exp.id]);
  });

  test("no page errors", () => {
    assert.deepEqual(browser.errors, []);
  });
});
