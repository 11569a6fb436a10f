// Layout gallery: every layout drawn with its robot start/goal areas and pedestrian start/end areas.
import { api, Layout, LayoutSummary } from "../api";
import { drawLayout, kColours, makeView } from "../draw";
import { probe } from "../probe";
import { PageContext, errorBox, h } from "../util";

const cache = new Map<string, Promise<Layout>>();

/** Layout geometry, fetched once per page load (layouts are immutable in the daemon). */
export function layoutGeometry(name: string): Promise<Layout> {
  let p = cache.get(name);
  if (!p) {
    p = api.layout(name);
    p.catch(() => cache.delete(name));
    cache.set(name, p);
  }
  return p;
}

function key(): HTMLElement {
  const item = (c: string, t: string) => {
    const s = h("span", { class: "swatch round" });
    s.style.borderColor = c;
    s.style.background = c + "22";
    return h("span", { class: "key-item" }, s, t);
  };
  const wall = h("span", { class: "swatch" });
  wall.style.background = kColours.wall;
  return h("div", { class: "map-key" }, h("span", { class: "key-item" }, wall, "walls"),
    item(kColours.start, "robot start (S)"), item(kColours.goal, "robot goal (G)"),
    item(kColours.pedStart, "pedestrian starts"), item(kColours.pedEnd, "pedestrian ends"), h("span", { class: "muted" }, "grid: 1 m"));
}

function card(s: LayoutSummary, ctx: PageContext): HTMLElement {
  const canvas = h("canvas", { "data-layout": s.name });
  const description = h("div", { class: "muted small" }, s.description ?? "");
  const pedestrians = (d?: number, m?: number) => `pedestrians: ${d ?? "?"} default, ${m ?? "?"} max`;
  const counts = h("div", { class: "small" }, pedestrians(s.default_pedestrians, s.max_pedestrians));
  const body = h("div", { class: "card-body" },
    h("div", { class: "card-title" }, h("a", { href: `#/layouts/${encodeURIComponent(s.name)}` }, s.name),
      s.test ? h("span", { class: "badge test" }, "test") : null),
    description, counts);
  const el = h("div", { class: "card layout-card" }, canvas, body);
  layoutGeometry(s.name).then(
    (l) => {
      if (!ctx.alive) return;
      drawLayout(makeView(canvas, l.world, 260), l, true);
      canvas.dataset.drawn = "1";
      // The geometry carries the same description and counts as the list (and is all a generated layout has).
      description.textContent = l.description ?? "";
      counts.textContent = pedestrians(l.default_pedestrians, l.max_pedestrians);
    },
    (e) => el.append(errorBox(e)),
  );
  return el;
}

export async function renderLayouts(root: HTMLElement, ctx: PageContext): Promise<void> {
  const t0 = performance.now();
  root.append(h("div", { class: "page-head" }, h("h1", null, "Layouts")), key());
  let items: LayoutSummary[];
  try {
    items = (await api.layouts()).items;
  } catch (e) {
    root.append(errorBox(e));
    return;
  }
  if (!ctx.alive) return;
  const grid = h("div", { class: "gallery", id: "layout-gallery" });
  // Training layouts first, then the test layouts, each alphabetical.
  const sorted = [...items].sort((a, b) => Number(!!a.test) - Number(!!b.test) || a.name.localeCompare(b.name));
  grid.append(...sorted.map((s) => card(s, ctx)));
  if (!items.length) grid.append(h("p", { class: "muted" }, "The daemon reports no layouts."));
  root.append(grid);
  // Generated layouts are named, not listed: a few training seeds of each family, drawn as the daemon
  // generates them (docs/layouts.md, "Procedural layouts", "Apartments" and "Apartments of rooms").
  const generated = h("div", { class: "gallery", id: "generated-gallery" });
  generated.append(...kGeneratedSamples.map((name) => card({ name, description: "generated" }, ctx)));
  root.append(
    h("h2", null, "Generated layouts (samples)"),
    h("p", { class: "muted small" },
      "PROC-<seed> (corridors, junctions, U-turns, halls, rooms), FLAT-<seed> (apartments along a hall) and " +
      "ROOMS-<seed> (apartments of rooms opening into each other) work wherever a layout name does; training " +
      "seeds 1-100, validation from 500000, test from 1000000."),
    generated,
  );
  await Promise.allSettled([...items.map((s) => layoutGeometry(s.name)), ...kGeneratedSamples.map(layoutGeometry)]);
  probe.timings.layouts = performance.now() - t0;
}

/** The generated layouts the gallery shows: the first training seeds of each family. */
export const kGeneratedSamples = [
  "PROC-1", "PROC-2", "PROC-3", "PROC-4", "FLAT-1", "FLAT-2", "FLAT-3", "FLAT-4", "ROOMS-1", "ROOMS-2",
];

export async function renderLayout(root: HTMLElement, ctx: PageContext, name: string): Promise<void> {
  root.append(h("p", { class: "crumbs" }, h("a", { href: "#/layouts" }, "Layouts"), " / ", name));
  let l: Layout;
  try {
    l = await layoutGeometry(name);
  } catch (e) {
    root.append(errorBox(e));
    return;
  }
  if (!ctx.alive) return;
  const canvas = h("canvas", { "data-layout": name });
  const w = l.world;
  root.append(
    h("div", { class: "page-head" }, h("h1", null, l.name)),
    h("p", { class: "muted" }, l.description ?? ""),
    h("p", { class: "small" },
      `world ${(w.max[0] - w.min[0]).toFixed(1)} × ${(w.max[1] - w.min[1]).toFixed(1)} m · ${l.obstacles.length} obstacles · ` +
      `${l.robot_routes.length} robot routes · pedestrians ${l.default_pedestrians ?? "?"} default, ${l.max_pedestrians ?? "?"} max`),
    key(),
    canvas,
  );
  drawLayout(makeView(canvas, l.world, Math.min(720, root.clientWidth - 16)), l, true);
}
