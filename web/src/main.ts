// Entry point: a hash router over the dashboard's pages.
//   #/                      experiments list
//   #/experiments/{id}      one experiment (curves, results, sweep, jobs)
//   #/episodes/{id}         episode replay
//   #/layouts               layout gallery;  #/layouts/{name} one layout, large
//   #/report                the reproduction ledger (#/report?experiments=exp-1,exp-2 for some experiments)
import "uplot/dist/uPlot.min.css";
import "./style.css";
import { probe } from "./probe";
import { PageContext, clear, h } from "./util";
import { getJson } from "./api";
import { renderExperiments } from "./pages/experiments";
import { renderExperiment } from "./pages/experiment";
import { renderReplay } from "./pages/replay";
import { renderLayouts, renderLayout } from "./pages/layouts";
import { renderReport } from "./pages/report";

type Render = (root: HTMLElement, ctx: PageContext, ...params: string[]) => void | Promise<void>;

const routes: [RegExp, string, Render][] = [
  [/^\/?$/, "experiments", renderExperiments],
  [/^\/experiments\/([^/]+)$/, "experiments", renderExperiment],
  [/^\/episodes\/([^/]+)$/, "experiments", renderReplay],
  [/^\/layouts\/?$/, "layouts", renderLayouts],
  [/^\/layouts\/([^/]+)$/, "layouts", renderLayout],
  [/^\/report\/?$/, "report", renderReport],
];

const app = document.getElementById("app")!;
let current: PageContext | null = null;

function route(): void {
  current?.dispose();
  const ctx = new PageContext();
  current = ctx;
  const path = decodeURIComponent(location.hash.replace(/^#/, "").split("?")[0]);
  clear(app);
  // "ready" belongs to the page that set it: a new route is not ready until its page says so.
  delete document.body.dataset.ready;
  probe.route = path || "/";
  probe.charts = {};
  probe.plots = {};
  probe.replay = null;
  for (const [re, nav, render] of routes) {
    const m = re.exec(path);
    if (!m) continue;
    document.querySelectorAll<HTMLAnchorElement>("header nav a").forEach((a) =>
      a.classList.toggle("active", a.dataset.nav === nav),
    );
    Promise.resolve(render(app, ctx, ...m.slice(1))).catch((e) => {
      if (ctx.alive) app.append(h("div", { class: "error" }, String(e instanceof Error ? e.message : e)));
    });
    return;
  }
  app.append(h("h1", null, "Not found"), h("p", null, h("a", { href: "#/" }, "Back to experiments")));
}

async function health(): Promise<void> {
  const el = document.getElementById("health")!;
  try {
    const r = await getJson<{ status: string }>("/healthz");
    el.textContent = r.status === "ok" ? "daemon ok" : `daemon: ${r.status}`;
    el.className = "health " + (r.status === "ok" ? "ok" : "bad");
  } catch {
    el.textContent = "daemon unreachable";
    el.className = "health bad";
  }
}

window.addEventListener("hashchange", route);
route();
health();
setInterval(health, 15000);
