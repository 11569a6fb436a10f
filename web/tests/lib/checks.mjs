// What a user of the dashboard would notice, checked in a real browser against whatever daemon serves
// `base` (the real socnavd, or the development mock). Every check compares what the page shows with what
// the REST API answers, so it holds for any data.
import assert from "node:assert/strict";
import { shot, shotOf } from "./browser.mjs";

export async function api(base, path, accept = "application/json") {
  const res = await fetch(base + path, { headers: { Accept: accept } });
  assert.equal(res.ok, true, `${path}: HTTP ${res.status}`);
  return accept === "application/json" ? res.json() : res.text();
}

const close = (a, b, tol = 1e-9) => Math.abs(a - b) <= tol * Math.max(1, Math.abs(a), Math.abs(b));

/** The experiments list shows the experiment with its status and a progress bar. */
export async function checkList(page, base, expId, tag) {
  await page.goto(`${base}/?poll=300#/`);
  const row = page.locator(`#experiments tr[data-id="${expId}"]`);
  await row.waitFor();
  const e = await api(base, `/v1/experiments/${expId}`);
  assert.equal(await row.getAttribute("data-status"), e.status);
  assert.match(await row.locator(".badge").innerText(), new RegExp(e.status));
  const label = await row.locator(".progress .label").innerText();
  assert.equal(label, `${(e.progress * 100).toFixed(0)}%`);
  await shot(page, `${tag}-list`);
}

/**
 * Curves: every stored point of every series of these metrics is on the chart at its env step, the mean
 * and band exist for policies with several seeds, and smoothing changes what is drawn but not the data.
 */
export async function checkCurves(page, base, expId, tag, metrics = ["train/return", "eval/success_rate"]) {
  await page.goto(`${base}/#/experiments/${expId}`);
  await page.waitForSelector("body[data-ready=experiment]");
  const curves = await api(base, `/v1/experiments/${expId}/curves?points=500`);
  let checked = 0;
  for (const metric of metrics) {
    const stored = curves.series.filter((s) => s.name === metric && s.points.length);
    if (!stored.length) continue;
    // Read back from the uPlot instance itself: u.data is what it draws, u.series[i].label names each line.
    const chart = await page.evaluate((m) => {
      const u = window.socnav.plots[m];
      const meta = window.socnav.charts[m];
      if (!u || !meta) return null;
      return {
        xAxis: meta.xAxis,
        x: Array.from(u.data[0]),
        series: u.series.slice(1).map((s, i) => ({ ...meta.series[i], label: s.label, y: Array.from(u.data[i + 1]) })),
        labelsAgree: u.series.slice(1).every((s, i) => s.label === meta.series[i].label),
      };
    }, metric);
    assert.ok(chart, `chart ${metric} exists`);
    assert.equal(chart.xAxis, "step");
    assert.ok(chart.labelsAgree, "probe metadata names the chart's own series");
    for (const s of stored) {
      const drawn = chart.series.find((c) => c.kind === "seed" && c.policy === s.policy && (c.seed ?? 0) === (s.seed ?? 0));
      assert.ok(drawn, `${metric}: a line for ${s.policy} seed ${s.seed}`);
      for (const [step, value] of s.points) {
        const i = chart.x.indexOf(step);
        assert.ok(i >= 0, `${metric} ${s.policy}/${s.seed}: step ${step} on the x axis`);
        assert.ok(drawn.y[i] !== null && close(drawn.y[i], value), `${metric} ${s.policy}/${s.seed} at ${step}: drawn ${drawn.y[i]}, stored ${value}`);
        checked++;
      }
      // Nothing drawn that is not stored.
      assert.equal(drawn.y.filter((v) => v !== null).length, s.points.length);
    }
    const seedsOf = new Map();
    for (const s of stored) seedsOf.set(s.policy, (seedsOf.get(s.policy) ?? 0) + 1);
    for (const [policy, n] of seedsOf) {
      if (n < 2) continue;
      assert.ok(chart.series.some((c) => c.kind === "mean" && c.policy === policy), `${metric}: mean line for ${policy}`);
      assert.equal(chart.series.filter((c) => c.kind === "band" && c.policy === policy).length, 2, `${metric}: band for ${policy}`);
    }
    // The canvas really has ink on it.
    const ink = await page.locator(`.chart[data-metric="${metric}"] canvas`).first().evaluate((c) => {
      const d = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      let n = 0;
      for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
      return n;
    });
    assert.ok(ink > 500, `${metric}: canvas drawn (${ink} inked pixels)`);
  }
  assert.ok(checked > 0, "some stored curve points were compared");

  // Smoothing: the drawn line changes, the stored points stay available.
  const metric = metrics.find((m) => curves.series.some((s) => s.name === m && s.points.length > 3));
  if (metric) {
    const before = await page.evaluate((m) => window.socnav.charts[m].series.find((s) => s.kind === "seed").y, metric);
    await page.locator("#smoothing").fill("0.9");
    await page.waitForFunction(
      ([m, b]) => JSON.stringify(window.socnav.charts[m].series.find((s) => s.kind === "seed").y) !== b,
      [metric, JSON.stringify(before)],
    );
    await shot(page, `${tag}-curves-smoothed`);
    await page.locator("#smoothing").fill("0");
    await page.waitForFunction(
      ([m, b]) => JSON.stringify(window.socnav.charts[m].series.find((s) => s.kind === "seed").y) === b,
      [metric, JSON.stringify(before)],
    );
    // Wall-time axis: same number of points per line.
    await page.locator("#x-axis").selectOption("wall");
    await page.waitForFunction((m) => window.socnav.charts[m]?.xAxis === "wall", metric);
    const wall = await page.evaluate((m) => window.socnav.charts[m], metric);
    const s0 = curves.series.find((s) => s.name === metric && s.points.length);
    const d0 = wall.series.find((c) => c.kind === "seed" && c.policy === s0.policy && (c.seed ?? 0) === (s0.seed ?? 0));
    assert.equal(d0.y.filter((v) => v !== null).length, s0.points.length);
    await page.locator("#x-axis").selectOption("step");
    await page.waitForFunction((m) => window.socnav.charts[m]?.xAxis === "step", metric);
  }
  await shot(page, `${tag}-experiment`);
  await shotOf(page.locator("#curves"), `${tag}-curves`);
  return checked;
}

/** The result table shows each stored number in its cell, highlights S < 90 and downloads CSV. */
export async function checkResults(page, base, expId, tag) {
  const { rows, families = [] } = await api(base, `/v1/experiments/${expId}/results`);
  if (!page.url().includes(`/experiments/${expId}`)) {
    await page.goto(`${base}/#/experiments/${expId}`);
    await page.waitForSelector("body[data-ready=experiment]");
  }
  assert.ok(rows.length > 0, "the experiment has result rows");
  const cells = await page.$$eval("#results-table td[data-metric]", (tds) =>
    tds.map((td) => ({
      policy: td.dataset.policy, layout: td.dataset.layout, pedestrians: Number(td.dataset.pedestrians),
      metric: td.dataset.metric, value: td.dataset.value, text: td.querySelector(".ours").textContent,
      title: td.querySelector(".ours").title,
      low: td.classList.contains("low"), paper: td.dataset.paper ?? "",
    })));
  for (const r of rows) {
    for (const m of ["S", "C", "PC", "OC", "TO", "PSO"]) {
      const c = cells.find((x) => x.policy === r.policy && x.layout === r.layout && x.pedestrians === r.pedestrians && x.metric === m);
      assert.ok(c, `cell ${r.policy}/${r.layout}/${r.pedestrians}/${m}`);
      if (r[m] === null) {
        assert.equal(c.value, "");
        assert.equal(c.text, "—");
        continue;
      }
      assert.ok(close(Number(c.value), r[m], 1e-12), `${r.policy}/${r.layout}/${r.pedestrians} ${m}: ${c.value} vs ${r[m]}`);
      assert.equal(c.text, m === "PSO" ? r[m].toFixed(2) : r[m].toFixed(1));
      if (m === "S") assert.equal(c.low, r.S < 90, `S ${r.S} highlighted iff below 90`);
      // Episodes drawn again because their first draw could not be set up are named in the cell's tooltip.
      assert.equal(c.title.includes(`${r.redrawn} episodes drawn again`), (r.redrawn ?? 0) > 0, `${r.layout}: ${c.title}`);
    }
  }
  // Procedural families: each one's S distribution as the daemon computed it.
  for (const f of families) {
    const shown = await page.$$eval(
      `#families-table tr[data-policy="${f.policy}"][data-family="${f.family}"][data-pedestrians="${f.pedestrians}"] td[data-stat]`,
      (tds) => Object.fromEntries(tds.map((td) => [td.dataset.stat, td.textContent])));
    assert.equal(shown.layouts, `${f.S.layouts} of ${f.cells}`, `${f.policy} ${f.family} layouts`);
    for (const k of ["median", "q25", "q75", "p10", "worst_decile_mean", "min", "mean"]) {
      assert.equal(shown[k], f.S[k] === null ? "—" : f.S[k].toFixed(1), `${f.policy} ${f.family} ${k}`);
    }
  }
  // The pedestrian profile that produced the figures is on the page (mock rows without one are the paper's).
  const profiles = [...new Set(rows.map((r) => r.profile ?? "paper"))];
  const shown = await page.locator("#results-profile").innerText();
  for (const p of profiles) assert.ok(shown.includes(p), `profile ${p} shown: "${shown}"`);
  const download = page.waitForEvent("download");
  await page.locator("#csv").click();
  const file = await download;
  const text = await (await file.createReadStream()).toArray().then((b) => Buffer.concat(b).toString("utf8"));
  assert.match(text.split("\n")[0], /^policy,layout,pedestrians/);
  assert.ok(text.trim().split("\n").length >= rows.length + 1, "CSV has a line per row");
  await shotOf(page.locator("#results"), `${tag}-results`);
  return { rows, cells, families };
}

/** Clicking a job shows its state, attempts and log. */
export async function checkJobs(page, base, expId) {
  const e = await api(base, `/v1/experiments/${expId}`);
  assert.ok(e.jobs.length > 0);
  const j = e.jobs[0];
  const row = page.locator(`#jobs tr[data-job="${j.id}"]`);
  assert.equal(await row.getAttribute("data-state"), j.state);
  await row.click();
  await page.waitForSelector("#job-log");
  const log = await api(base, `/v1/jobs/${j.id}/log`, "text/plain");
  const shown = await page.locator("#job-log").innerText();
  assert.equal(shown.trim(), (log || "(empty log)").trim());
}

/** The replay draws the episode's frames and advances while playing; scrubbing reaches the outcome. */
export async function checkReplay(page, base, episodeId, tag) {
  const ep = await api(base, `/v1/episodes/${episodeId}`);
  await page.goto(`${base}/#/episodes/${episodeId}`);
  await page.waitForFunction(() => window.socnav.replay !== null);
  const first = await page.evaluate(() => window.socnav.replay);
  assert.equal(first.frames, ep.frames.length);
  assert.equal(first.outcome, ep.outcome);
  await shot(page, `${tag}-replay-start`);
  if (ep.frames.length > 2) {
    await page.waitForFunction((f) => window.socnav.replay.frame > f + 1, first.frame, { timeout: 10000 });
    await page.locator("button.play").click(); // pause
    const paused = await page.evaluate(() => window.socnav.replay.frame);
    await page.waitForTimeout(400);
    assert.equal(await page.evaluate(() => window.socnav.replay.frame), paused, "pause stops the animation");
    await shot(page, `${tag}-replay-mid`);
  }
  // A frame where the robot is inside a pedestrian's personal space lights that ring.
  const reach = ep.robot_radius + ep.pedestrian_radius + ep.personal_space;
  const close = ep.frames.findIndex((f) => f.pedestrians.some(([x, y]) => Math.hypot(x - f.robot[0], y - f.robot[1]) < reach));
  if (close >= 0) {
    await page.locator("input.scrub").fill(String(close));
    await page.waitForFunction((n) => window.socnav.replay.frame === n, close);
    assert.match(await page.locator("#app").innerText(), /inside \d+ personal space/);
    await shot(page, `${tag}-replay-personal-space`);
  }
  await page.locator("input.scrub").fill(String(ep.frames.length - 1));
  await page.waitForFunction((n) => window.socnav.replay.frame === n - 1, ep.frames.length);
  assert.equal(await page.locator("#replay").getAttribute("data-frame"), String(ep.frames.length - 1));
  await shot(page, `${tag}-replay-end`);
  return ep;
}

/** Every layout of GET /v1/layouts is drawn in the gallery. */
export async function checkLayouts(page, base, tag) {
  const { items } = await api(base, "/v1/layouts");
  await page.goto(`${base}/#/layouts`);
  if (items.length) {
    await page.waitForFunction((n) => document.querySelectorAll("#layout-gallery canvas[data-drawn]").length === n, items.length);
  }
  const names = await page.$$eval("#layout-gallery canvas[data-drawn]", (cs) => cs.map((c) => c.dataset.layout));
  assert.deepEqual(names.sort(), items.map((l) => l.name).sort());
  await shot(page, `${tag}-layouts`);
  return items.length;
}

/**
 * The gallery's generated samples: each card drawn from the daemon's geometry of that name (walls beyond
 * the world's border, routes), with the description the generator gave it. Returns the names drawn.
 */
export async function checkGeneratedLayouts(page, base, names) {
  await page.goto(`${base}/#/layouts`);
  await page.waitForFunction((n) => document.querySelectorAll("#generated-gallery canvas[data-drawn]").length === n, names.length);
  const cards = await page.$$eval("#generated-gallery .layout-card", (cs) => cs.map((c) => ({
    name: c.querySelector("canvas").dataset.layout, text: c.innerText,
  })));
  assert.deepEqual(cards.map((c) => c.name), names);
  for (const c of cards) {
    const geometry = await api(base, `/v1/layouts/${c.name}`);
    assert.ok(geometry.obstacles.length > 4, `${c.name} has walls`);
    assert.ok(geometry.robot_routes.length >= 1, `${c.name} has routes`);
    assert.ok(c.text.includes(geometry.description), `${c.name}'s card shows "${geometry.description}"`);
  }
  return cards.map((c) => c.name);
}

/**
 * The Reproduction page: for every profile of GET /v1/report, each claim's verdict and each cell's paper
 * value, our value with its interval and the verdict, exactly as the report JSON has them (the page must
 * not judge anything itself). The paper profile shows every cell; other profiles only the measured ones.
 * Returns the report and the cells read from the page.
 */
export async function checkReport(page, base, tag) {
  await page.goto(`${base}/?r=${Date.now()}#/report`);
  await page.waitForSelector("body[data-ready=report]");
  const rep = await api(base, "/v1/report");
  const fmt = (m, v) => v.toFixed(m === "PSO" ? 2 : 1);
  const range = (m, ci) => `[${fmt(m, ci[0])}, ${fmt(m, ci[1])}]`;
  const shown = await page.$$eval("section.ledger", (secs) => secs.map((s) => ({
    profile: s.dataset.profile,
    claims: [...s.querySelectorAll("tr[data-claim]")].map((tr) => ({
      number: Number(tr.dataset.claim), verdict: tr.lastElementChild.innerText.trim(),
      results: [...tr.querySelectorAll("li[data-result]")].map((li) => li.dataset.result),
    })),
    cells: [...s.querySelectorAll("tr[data-metric]")].map((tr) => ({
      table: tr.dataset.table, policy: tr.dataset.policy, test: tr.dataset.test,
      pedestrians: Number(tr.dataset.pedestrians), metric: tr.dataset.metric,
      paper: tr.children[5].innerText.trim(), ours: tr.children[6].innerText.trim(),
      verdict: tr.children[9].innerText.trim(),
    })),
  })));
  assert.deepEqual(shown.map((s) => s.profile), rep.profiles.map((g) => g.profile));
  const cells = [];
  rep.profiles.forEach((g, gi) => {
    const sec = shown[gi];
    assert.deepEqual(sec.claims.map((c) => [c.number, c.verdict, c.results]),
      g.claims.map((c) => [c.number, c.verdict, c.conditions.map((cd) => cd.result)]), `${g.profile}: claims`);
    const expected = [];
    for (const r of g.rows) {
      if (g.profile !== "paper" && !r.ours) continue;
      for (const m of ["S", "C", "PC", "OC", "TO", "PSO"]) {
        const c = r.metrics[m];
        if (!c) continue;
        expected.push({
          table: r.table, policy: r.policy, test: r.test, pedestrians: r.pedestrians, metric: m,
          paper: `${fmt(m, c.paper)} ${range(m, c.paper_ci)}`,
          ours: c.verdict === "missing" ? "—" : `${fmt(m, c.mean)} ${range(m, c.ci)}`, verdict: c.verdict,
        });
      }
    }
    // Same cells in the same order: the page groups rows by table, which keeps results.csv's order.
    const byTable = (xs) => [...xs].sort((a, b) => a.table.localeCompare(b.table));
    assert.deepEqual(byTable(sec.cells), byTable(expected), `${g.profile}: cells`);
    cells.push(...sec.cells.map((c) => ({ ...c, profile: g.profile })));
  });
  const md = await api(base, "/v1/report", "text/markdown");
  assert.match(md, /^# Reproduction ledger/);
  await shot(page, `${tag}-report`);
  return { rep, cells };
}
