// The dashboard in headless Chromium against the development mock (tests/mock-server.mjs and fixtures):
// the pages, live updates, the paper's numbers, the 20 runs x 500 points draw time. The same checks run
// against the real daemon in dashboard.socnavd.test.mjs.
import assert from "node:assert/strict";
import { existsSync, writeFileSync, mkdirSync } from "node:fs";
import { join } from "node:path";
import { after, before, describe, test } from "node:test";
import { kArtifacts, kChromium, launch, shot, shotOf } from "./lib/browser.mjs";
import { api, checkCurves, checkGeneratedLayouts, checkJobs, checkLayouts, checkList, checkReplay, checkReport, checkResults } from "./lib/checks.mjs";
import { startMock } from "./mock-server.mjs";

const dist = new URL("../dist/index.html", import.meta.url);
const skip = !existsSync(kChromium) ? `no Chromium at ${kChromium}` : !existsSync(dist) ? "web/dist is not built: run npm run build" : false;

describe("dashboard against the mock API", { skip }, () => {
  let mock, browser, page;
  before(async () => {
    mock = await startMock({ runSeconds: 30 });
    browser = await launch();
    page = browser.page;
  });
  after(async () => {
    await browser?.close();
    await mock?.close();
  });

  test("experiments list shows every experiment, live progress of the running one", async () => {
    await checkList(page, mock.url, "exp-000001", "mock");
    const rows = await page.$$eval("#experiments tbody tr[data-id]", (trs) => trs.map((t) => t.dataset.id));
    const { items } = await api(mock.url, "/v1/experiments");
    assert.deepEqual(rows, items.map((e) => e.id));
    const label = () => page.locator('tr[data-id="exp-000002"] .progress .label').innerText();
    const p0 = parseInt(await label());
    await page.waitForFunction((p) => parseInt(document.querySelector('tr[data-id="exp-000002"] .progress .label').textContent) > p, p0, { timeout: 8000 });
    assert.notEqual(await page.locator('tr[data-id="exp-000002"] td.eta').innerText(), "—");
  });

  test("curves carry every stored point, with mean and band across seeds", async () => {
    const n = await checkCurves(page, mock.url, "exp-000001", "mock");
    assert.ok(n >= 8 * 500, `compared ${n} points`);
  });

  test("result table holds the stored numbers and the paper's beside them", async () => {
    const { cells } = await checkResults(page, mock.url, "exp-000001", "mock");
    // Table II: PI_T1 on WALLS-H with 6 pedestrians, S = 96.00; Tables II and IV disagree on WALLS-I/4.
    const t1h = cells.find((c) => c.policy === "T1" && c.layout === "WALLS-H" && c.pedestrians === 6 && c.metric === "S");
    assert.equal(t1h.paper, "96.0");
    const t1i = cells.find((c) => c.policy === "T1" && c.layout === "WALLS-I" && c.pedestrians === 4 && c.metric === "S");
    assert.equal(t1i.paper, "93.5 98.0");
    const ros = cells.find((c) => c.policy === "ROS-NAV" && c.layout === "WALLS-I" && c.pedestrians === 16 && c.metric === "TO");
    assert.equal(ros.paper, "35.0");
    // T2 was not run at 6+ pedestrians in the paper: no paper number there.
    const t2 = cells.find((c) => c.policy === "T2" && c.layout === "WALLS-I" && c.pedestrians === 8 && c.metric === "S");
    assert.equal(t2.paper, "");
  });

  test("pedestrian sweep: S against pedestrian count per policy, the paper's Table IV dashed", async () => {
    const sweep = await page.evaluate(() => window.socnav.charts["sweep/WALLS-I"]);
    assert.deepEqual(sweep.x, [4, 6, 8, 12, 16]);
    const t1 = sweep.series.find((s) => s.policy === "T1" && s.kind === "mean");
    assert.deepEqual(t1.y, [96.0, 93.0, 89.25, 86.5, 81.0]);
    const paper = sweep.series.find((s) => s.policy === "ROS-NAV" && s.kind === "paper");
    assert.deepEqual(paper.y, [90.0, 77.5, 74.0, 70.33, 62.0]);
    await shotOf(page.locator("#sweep"), "mock-sweep");
  });

  test("jobs show state, attempts and the log", async () => {
    await checkJobs(page, mock.url, "exp-000001");
    await page.goto(`${mock.url}/#/experiments/exp-000004`);
    await page.waitForSelector("body[data-ready=experiment]");
    await page.locator('#jobs tr[data-job="job-000301"]').click();
    await page.waitForSelector("#job-detail .error");
    assert.match(await page.locator("#job-detail").innerText(), /attempts 3/);
    assert.match(await page.locator("#job-log").innerText(), /NaN in critic loss/);
    await shot(page, "mock-failed-job");
  });

  test("a running experiment's curves grow live", async () => {
    await page.goto(`${mock.url}/?poll=300#/experiments/exp-000002`);
    await page.waitForSelector("body[data-ready=experiment]");
    const count = () => page.evaluate(() => window.socnav.charts["train/return"].raw[0].points.length);
    const n0 = await count();
    await page.waitForFunction((n) => window.socnav.charts["train/return"].raw[0].points.length > n + 5, n0, { timeout: 8000 });
    assert.ok((await count()) > n0);
  });

  test("20 runs x 500 points draw in well under a second", async () => {
    const times = [];
    for (let i = 0; i < 3; i++) {
      await page.goto(`${mock.url}/#/layouts`);
      await page.goto(`${mock.url}/#/experiments/exp-000005`);
      await page.waitForSelector("body[data-ready=experiment]");
      // Wait for a frame so the canvases are on screen, then read the times.
      await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => r())));
      times.push(await page.evaluate(() => ({ ...window.socnav.timings })));
    }
    const chart = await page.evaluate(() => window.socnav.charts["train/return"]);
    assert.equal(chart.raw.length, 20);
    assert.ok(chart.raw.every((r) => r.points.length === 500));
    // Judged on the median of 3 loads (the 2-core machine is often busy compiling); the worst is reported.
    const median = (k) => times.map((t) => t[k]).sort((a, b) => a - b)[1];
    const worst = (k) => Math.max(...times.map((t) => t[k]));
    const draw = (t) => Math.max(t["draw:train/return"], t["draw:eval/success_rate"]);
    const figures = {
      runs: 20, points_per_run: 500,
      draw_ms_median: times.map(draw).sort((a, b) => a - b)[1], draw_ms_worst: Math.max(...times.map(draw)),
      shaping_ms_median: median("curves"), experiment_page_ms_median: median("experimentPage"),
      experiment_page_ms_worst: worst("experimentPage"), samples: times,
    };
    mkdirSync(kArtifacts, { recursive: true });
    writeFileSync(join(kArtifacts, "draw-times.json"), JSON.stringify(figures, null, 2));
    console.log(`# draw 20 runs x 500 points: data to drawn charts ${figures.draw_ms_median.toFixed(0)} ms median, ` +
      `${figures.draw_ms_worst.toFixed(0)} ms worst; page ready ${figures.experiment_page_ms_median.toFixed(0)} ms median`);
    assert.ok(figures.draw_ms_median < 500, `charts drawn in ${figures.draw_ms_median} ms`);
    assert.ok(figures.experiment_page_ms_median < 1000, `page ready in ${figures.experiment_page_ms_median} ms`);
    await shotOf(page.locator("#curves"), "mock-curves-20x500");
  });

  test("replay advances frames, pauses, and scrubs to the outcome", async () => {
    const ep = await checkReplay(page, mock.url, "ep-000003", "mock");
    assert.equal(ep.layout, "WALLS-H");
    // A pedestrian passes the robot close enough to light its personal-space ring.
    assert.match(await page.locator("#app").innerText(), /success/);
  });

  test("layout gallery draws every layout", async () => {
    const n = await checkLayouts(page, mock.url, "mock");
    assert.ok(n >= 1);
  });

  test("layout gallery draws the generated samples with their descriptions", async () => {
    const names = await checkGeneratedLayouts(page, mock.url, ["PROC-1", "PROC-2", "PROC-3", "PROC-4", "FLAT-1", "FLAT-2", "FLAT-3", "FLAT-4", "ROOMS-1", "ROOMS-2"]);
    assert.equal(names.length, 10);
  });

  test("one layout drawn large, with its figures", async () => {
    await page.goto(`${mock.url}/#/layouts/WALLS-H`);
    await page.waitForSelector('canvas[data-layout="WALLS-H"]');
    assert.match(await page.locator("#app").innerText(), /20\.0 × 20\.0 m · \d+ obstacles · 3 robot routes/);
    await shot(page, "mock-layout-walls-h");
  });

  test("reproduction page shows every cell and claim verdict of the report", async () => {
    const { rep, cells } = await checkReport(page, mock.url, "mock");
    // The fixture: bench run 8 (T1 with 4 seeds, T2 and T4 with 2) under the courteous profile, Table II.
    assert.deepEqual(rep.profiles.map((g) => g.profile), ["paper", "courteous"]);
    assert.ok(cells.filter((c) => c.profile === "paper").every((c) => c.verdict === "missing"));
    const t2h = cells.find((c) => c.profile === "courteous" && c.policy === "PI_T2" && c.test === "WALLS-H" && c.metric === "S");
    assert.equal(t2h.verdict, "better");
    assert.equal(await page.locator('section[data-profile="courteous"] tr[data-claim="2"]').getAttribute("data-verdict"), "does not hold");
    // Only measured rows under a profile other than the paper's: 3 policies x G/H/I of Table II, and T1's
    // WALLS-H (Table III) and WALLS-I/4 (Table IV) filled from the same experiment.
    const measured = cells.filter((c) => c.profile === "courteous" && c.metric === "S");
    assert.deepEqual(measured.map((c) => c.table).sort(), [...Array(9).fill("II"), "III", "IV"]);
  });

  test("no page errors", () => {
    assert.deepEqual(browser.errors, []);
  });
});
