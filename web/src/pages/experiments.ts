// The experiments list: status, progress and ETA of each experiment, refreshed while any is live.
import { api, Experiment } from "../api";
import { PageContext, clear, errorBox, fmtDate, fmtDuration, h, pollInterval, progressBar, statusBadge } from "../util";

const kLive = new Set(["queued", "running"]);

function countStates(jobs: { state: string }[]): Record<string, number> {
  const c: Record<string, number> = {};
  for (const j of jobs) c[j.state] = (c[j.state] ?? 0) + 1;
  return c;
}

/** "took 4m 10s" for a finished experiment whose start and end the daemon reports. */
function took(e: Experiment): string {
  if (!e.started_at || !e.finished_at) return "—";
  const s = (Date.parse(e.finished_at) - Date.parse(e.started_at)) / 1000;
  return isFinite(s) ? `took ${fmtDuration(s)}` : "—";
}

export async function renderExperiments(root: HTMLElement, ctx: PageContext): Promise<void> {
  const status = h("p", { class: "muted" }, "Loading…");
  const tbody = h("tbody");
  const more = h("button", { class: "more", hidden: true }, "Load more");
  const table = h(
    "table",
    { class: "list", id: "experiments" },
    h(
      "thead",
      null,
      h("tr", null, h("th", null, "Name"), h("th", null, "ID"), h("th", null, "Status"),
        h("th", { class: "w-progress" }, "Progress"), h("th", null, "ETA / took"), h("th", null, "Jobs"), h("th", null, "Created")),
    ),
    tbody,
  );
  root.append(
    h("div", { class: "page-head" }, h("h1", null, "Experiments"), status),
    table,
    more,
    h("p", { class: "hint" }, "Submit an experiment with ",
      h("code", null, "curl -X POST -H 'Content-Type: application/json' -d @SPEC.json http://HOST/v1/experiments"),
      "; it appears here and updates live."),
  );

  // The first page is re-polled; pages loaded with "Load more" stay as loaded, after it.
  let first: Experiment[] = [];
  let older: Experiment[] = [];
  let items: Experiment[] = [];
  let cursor: string | null = null;
  let cursorKnown = false;

  const merge = () => {
    const seen = new Set(first.map((e) => e.id));
    items = [...first, ...older.filter((e) => !seen.has(e.id))];
  };

  const draw = () => {
    clear(tbody);
    if (!items.length) {
      tbody.append(h("tr", null, h("td", { colspan: 7, class: "muted" }, "No experiments yet.")));
    }
    for (const e of items) {
      const counts = e.job_counts ?? countStates(e.jobs ?? []);
      const total = Object.values(counts).reduce((a, n) => a + n, 0);
      const done = counts.succeeded ?? 0;
      const failed = counts.failed ?? 0;
      tbody.append(
        h(
          "tr",
          { "data-id": e.id, "data-status": e.status },
          h("td", null, h("a", { href: `#/experiments/${encodeURIComponent(e.id)}` }, e.name || e.id)),
          h("td", { class: "mono" }, e.id),
          h("td", null, statusBadge(e.status)),
          h("td", null, progressBar(e.progress, e.status)),
          h("td", { class: "eta" }, kLive.has(e.status) ? fmtDuration(e.eta_seconds) : took(e)),
          h("td", null, total ? `${done}/${total}${failed ? `, ${failed} failed` : ""}${counts.running ? `, ${counts.running} running` : ""}` : ""),
          h("td", { class: "mono" }, fmtDate(e.created_at)),
        ),
      );
    }
    const live = items.filter((e) => kLive.has(e.status)).length;
    status.textContent = `${items.length} experiment${items.length === 1 ? "" : "s"}` +
      (live ? ` · ${live} live, refreshing` : "");
  };

  const loadFirst = async () => {
    const page = await api.experiments();
    first = page.items;
    if (!cursorKnown) {
      cursor = page.next_cursor;
      cursorKnown = true;
    }
    more.hidden = cursor === null;
    merge();
    draw();
  };

  more.addEventListener("click", async () => {
    if (!cursor) return;
    more.disabled = true;
    try {
      const page = await api.experiments(cursor);
      older.push(...page.items);
      cursor = page.next_cursor;
      merge();
      more.hidden = cursor === null;
      draw();
    } catch (e) {
      root.append(errorBox(e));
    } finally {
      more.disabled = false;
    }
  });

  try {
    await loadFirst();
  } catch (e) {
    status.replaceWith(errorBox(e));
    return;
  }
  const fast = pollInterval();
  let idleTicks = 0;
  ctx.every(fast, async () => {
    // Live experiments refresh every tick; an idle list still checks now and then for new submissions.
    const live = items.some((e) => kLive.has(e.status));
    if (!live && ++idleTicks % 5 !== 0) return;
    await loadFirst();
  });
}
