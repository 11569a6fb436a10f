// A development stand-in for socnavd: serves web/dist and the REST API of docs/api.md from the fixtures in
// tests/fixtures/ (regenerate them with `node tests/fixtures/generate.mjs`). Not a test target for the final
// checks, which run against the real daemon (tests/dashboard.socnavd.test.mjs).
//
//   node tests/mock-server.mjs [--port 8080] [--dist DIR]
//
// exp-000002 plays a running experiment: its progress grows and its curve points appear over ~60 s
// (SOCNAV_MOCK_RUN_S overrides), counted from the server's start.
import { createServer } from "node:http";
import { existsSync, readFileSync, statSync } from "node:fs";
import { dirname, extname, join, normalize } from "node:path";
import { fileURLToPath, pathToFileURL } from "node:url";

const here = dirname(fileURLToPath(import.meta.url));
const fixtures = join(here, "fixtures");
const load = (f) => JSON.parse(readFileSync(join(fixtures, f), "utf8"));

const kTypes = {
  ".html": "text/html; charset=utf-8", ".js": "text/javascript", ".css": "text/css", ".json": "application/json",
  ".csv": "text/csv", ".png": "image/png", ".svg": "image/svg+xml",
};

function downsample(points, n) {
  if (points.length <= n) return points;
  // Buckets of steps, each bucket's mean (as the daemon documents).
  const out = [];
  const per = points.length / n;
  for (let b = 0; b < n; b++) {
    const bucket = points.slice(Math.floor(b * per), Math.floor((b + 1) * per));
    if (!bucket.length) continue;
    const m = (k) => bucket.reduce((a, p) => a + p[k], 0) / bucket.length;
    out.push([Math.round(m(0)), m(1), m(2)]);
  }
  return out;
}

export function startMock({ port = 0, host = "127.0.0.1", dist = join(here, "..", "dist"), runSeconds } = {}) {
  const experiments = load("experiments.json");
  const curves = load("curves.json");
  const results = load("results.json");
  const layouts = load("layouts.json");
  // Shipped layouts from the repository's files; the gallery's generated samples (PROC-1..4, FLAT-1..4, ROOMS-1..2) as
  // the daemon served them (GET /v1/layouts/NAME of socnavd, saved as generated-geometry.json).
  const geometry = { ...load("layout-geometry.json"), ...load("generated-geometry.json") };
  const episodes = load("episodes.json");
  const logs = load("logs.json");
  // The reproduction report as socnav-report made it from the committed bench/results/paper experiments.
  const report = load("report.json");
  const reportMd = readFileSync(join(fixtures, "report.md"), "utf8");
  const started = Date.now();
  const runS = runSeconds ?? Number(process.env.SOCNAV_MOCK_RUN_S ?? 60);

  /** The running experiment's state now: fraction f of its run elapsed. */
  const liveFraction = () => Math.min(1, (Date.now() - started) / 1000 / runS);
  const view = (e) => {
    if (e.status !== "running") return e;
    const f = liveFraction();
    const progress = 0.05 + 0.9 * f;
    return {
      ...e, progress, eta_seconds: Math.max(0, (1 - f) * runS),
      jobs: e.jobs.map((j) => (j.kind === "train" ? { ...j, progress: Math.min(1, progress) } : j)),
    };
  };
  const liveSeries = (id) => {
    const all = curves[id] ?? [];
    const e = experiments.find((x) => x.id === id);
    if (!e || e.status !== "running") return all;
    const f = 0.05 + 0.9 * liveFraction();
    return all.map((s) => ({ ...s, points: s.points.slice(0, Math.max(1, Math.floor(s.points.length * f))) }));
  };

  const problem = (res, status, title, detail = "") => {
    res.writeHead(status, { "Content-Type": "application/problem+json" });
    res.end(JSON.stringify({ type: "about:blank", title, status, detail }));
  };
  const json = (res, body, status = 200) => {
    res.writeHead(status, { "Content-Type": "application/json" });
    res.end(JSON.stringify(body));
  };

  const server = createServer((req, res) => {
    const url = new URL(req.url, "http://x");
    const p = url.pathname;
    let m;
    if (p === "/healthz") return json(res, { status: "ok" });
    if (p === "/v1/experiments" && req.method === "GET") {
      const limit = Math.max(1, Math.min(200, Number(url.searchParams.get("limit") ?? 50)));
      const start = Number(url.searchParams.get("cursor") ?? 0);
      const sorted = [...experiments].sort((a, b) => b.id.localeCompare(a.id)).map(view);
      const items = sorted.slice(start, start + limit).map(({ spec, ...summary }) => summary);
      return json(res, { items, next_cursor: start + limit < sorted.length ? String(start + limit) : null });
    }
    if ((m = /^\/v1\/experiments\/([^/]+)$/.exec(p))) {
      const e = experiments.find((x) => x.id === m[1]);
      return e ? json(res, view(e)) : problem(res, 404, "Not Found", `no experiment ${m[1]}`);
    }
    if ((m = /^\/v1\/experiments\/([^/]+)\/cancel$/.exec(p)) && req.method === "POST") {
      const e = experiments.find((x) => x.id === m[1]);
      if (!e) return problem(res, 404, "Not Found", `no experiment ${m[1]}`);
      if (e.status === "running" || e.status === "queued") e.status = "cancelled";
      return json(res, view(e), 202);
    }
    if ((m = /^\/v1\/experiments\/([^/]+)\/results$/.exec(p))) {
      if (!experiments.some((x) => x.id === m[1])) return problem(res, 404, "Not Found", `no experiment ${m[1]}`);
      const rows = results[m[1]] ?? [];
      if ((req.headers.accept ?? "").includes("text/csv")) {
        const ms = ["S", "C", "PC", "OC", "TO", "PSO"];
        const head = ["policy", "layout", "pedestrians", "runs", "episodes", ...ms, ...ms.flatMap((k) => [`${k}_lo`, `${k}_hi`])];
        const lines = rows.map((r) => [r.policy, r.layout, r.pedestrians, r.runs, r.episodes, ...ms.map((k) => r[k]), ...ms.flatMap((k) => r[`${k}_ci`])].join(","));
        res.writeHead(200, { "Content-Type": "text/csv" });
        return res.end([head.join(","), ...lines].join("\n") + "\n");
      }
      return json(res, { experiment: m[1], rows });
    }
    if (p === "/v1/report") {
      if ((req.headers.accept ?? "").includes("text/markdown") || url.searchParams.get("format") === "markdown") {
        res.writeHead(200, { "Content-Type": "text/markdown; charset=utf-8" });
        return res.end(reportMd);
      }
      return json(res, report);
    }
    if ((m = /^\/v1\/experiments\/([^/]+)\/curves$/.exec(p))) {
      if (!experiments.some((x) => x.id === m[1])) return problem(res, 404, "Not Found", `no experiment ${m[1]}`);
      const n = Math.max(1, Math.min(5000, Number(url.searchParams.get("points") ?? 500)));
      return json(res, { experiment: m[1], series: liveSeries(m[1]).map((s) => ({ ...s, points: downsample(s.points, n) })) });
    }
    if ((m = /^\/v1\/jobs\/([^/]+)(\/log)?$/.exec(p))) {
      const e = experiments.find((x) => x.jobs.some((j) => j.id === m[1]));
      if (!e) return problem(res, 404, "Not Found", `no job ${m[1]}`);
      if (m[2]) {
        res.writeHead(200, { "Content-Type": "text/plain" });
        return res.end(logs[m[1]] ?? logs.default);
      }
      const j = view(e).jobs.find((x) => x.id === m[1]);
      return json(res, {
        ...j, spec: { kind: j.kind, name: `${j.policy}/seed-${j.seed}`, seed: j.seed },
        started_at: j.state === "pending" || j.state === "queued" ? null : "2026-12-14T17:00:01Z",
        finished_at: ["succeeded", "failed", "cancelled"].includes(j.state) ? "2026-12-14T17:10:41Z" : null,
        error: j.state === "failed" ? "worker exited with status 3: NaN in critic loss" : null,
        artifacts: j.state === "succeeded" && j.kind === "train" ? [{ name: "policy.pt", url: `/v1/jobs/${j.id}/artifacts/policy.pt`, bytes: 812345 }] : [],
      });
    }
    if (p === "/v1/layouts") return json(res, layouts);
    if ((m = /^\/v1\/layouts\/([^/]+)$/.exec(p))) {
      const l = geometry[decodeURIComponent(m[1])];
      return l ? json(res, l) : problem(res, 404, "Not Found", `no layout ${m[1]}`);
    }
    if ((m = /^\/v1\/episodes\/([^/]+)$/.exec(p))) {
      // Every recorded id of the fixtures replays the one synthetic WALLS-H episode.
      const ep = episodes[m[1]] ?? (m[1].startsWith("ep-") ? Object.values(episodes)[0] : null);
      return ep ? json(res, ep) : problem(res, 404, "Not Found", `no episode ${m[1]}`);
    }
    if (p.startsWith("/v1/")) return problem(res, 404, "Not Found", p);

    // Static dashboard at "/" and "/ui/".
    let rel = p.replace(/^\/ui(\/|$)/, "/");
    if (rel === "/" || rel === "") rel = "/index.html";
    const file = normalize(join(dist, rel));
    if (!file.startsWith(normalize(dist)) || !existsSync(file) || !statSync(file).isFile()) {
      return problem(res, 404, "Not Found", p);
    }
    res.writeHead(200, { "Content-Type": kTypes[extname(file)] ?? "application/octet-stream" });
    res.end(readFileSync(file));
  });
  return new Promise((resolve) => {
    server.listen(port, host, () => {
      const { port: bound } = server.address();
      resolve({ server, url: `http://${host}:${bound}`, close: () => new Promise((r) => server.close(r)) });
    });
  });
}

if (import.meta.url === pathToFileURL(process.argv[1]).href) {
  const arg = (k, d) => {
    const i = process.argv.indexOf(k);
    return i > 0 ? process.argv[i + 1] : d;
  };
  const { url } = await startMock({ port: Number(arg("--port", 8080)), dist: arg("--dist", undefined) });
  console.log(`mock socnavd on ${url}`);
}
