// Small DOM and formatting helpers shared by the pages.

type Child = Node | string | number | null | undefined | false;
type Attrs = Record<string, string | number | boolean | null | undefined | ((ev: Event) => void)>;

/** h("a", {href: "#/"}, "text") builds an element; on* attributes become listeners. */
export function h<K extends keyof HTMLElementTagNameMap>(
  tag: K,
  attrs: Attrs | null = null,
  ...children: (Child | Child[])[]
): HTMLElementTagNameMap[K] {
  const el = document.createElement(tag);
  if (attrs) {
    for (const [k, v] of Object.entries(attrs)) {
      if (v === null || v === undefined || v === false) continue;
      if (typeof v === "function") el.addEventListener(k.slice(2).toLowerCase(), v);
      else if (k === "class") el.className = String(v);
      else if (v === true) el.setAttribute(k, "");
      else el.setAttribute(k, String(v));
    }
  }
  for (const c of children.flat()) {
    if (c === null || c === undefined || c === false) continue;
    el.append(c instanceof Node ? c : String(c));
  }
  return el;
}

export function clear(el: Element): void {
  while (el.firstChild) el.removeChild(el.firstChild);
}

/** "1h 02m", "4m 10s", "12s"; null or negative reads as a dash. */
export function fmtDuration(seconds: number | null | undefined): string {
  if (seconds === null || seconds === undefined || !isFinite(seconds) || seconds < 0) return "—";
  const s = Math.round(seconds);
  if (s < 60) return `${s}s`;
  const m = Math.floor(s / 60);
  if (m < 60) return `${m}m ${String(s % 60).padStart(2, "0")}s`;
  const hr = Math.floor(m / 60);
  if (hr < 48) return `${hr}h ${String(m % 60).padStart(2, "0")}m`;
  return `${Math.floor(hr / 24)}d ${hr % 24}h`;
}

export function fmtNum(v: number | null | undefined, digits = 2): string {
  if (v === null || v === undefined || !isFinite(v)) return "—";
  return v.toFixed(digits);
}

export function fmtSteps(v: number): string {
  if (Math.abs(v) >= 1e6) return (v / 1e6).toFixed(v % 1e6 === 0 ? 0 : 1) + "M";
  if (Math.abs(v) >= 1e3) return (v / 1e3).toFixed(v % 1e3 === 0 ? 0 : 1) + "k";
  return String(Math.round(v));
}

export function fmtDate(iso: string | null | undefined): string {
  if (!iso) return "—";
  const d = new Date(iso);
  if (isNaN(d.getTime())) return iso;
  return d.toISOString().replace("T", " ").slice(0, 16) + "Z";
}

export function statusBadge(status: string): HTMLSpanElement {
  return h("span", { class: `badge st-${status}` }, status);
}

export function progressBar(fraction: number, status?: string): HTMLDivElement {
  const f = Math.max(0, Math.min(1, isFinite(fraction) ? fraction : 0));
  const bar = h("div", { class: `progress ${status ? "st-" + status : ""}`, title: `${(f * 100).toFixed(1)}%` });
  const fill = h("div", { class: "fill" });
  fill.style.width = `${(f * 100).toFixed(1)}%`;
  bar.append(fill, h("span", { class: "label" }, `${(f * 100).toFixed(0)}%`));
  return bar;
}

export function errorBox(err: unknown): HTMLDivElement {
  const msg = err instanceof Error ? err.message : String(err);
  return h("div", { class: "error" }, msg);
}

/** Ten colours that stay apart on white (Tableau 10). */
export const kPalette = [
  "#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f",
  "#edc948", "#b07aa1", "#ff9da7", "#9c755f", "#bab0ac",
];

export function colour(i: number): string {
  return kPalette[((i % kPalette.length) + kPalette.length) % kPalette.length];
}

/** #rrggbb + alpha in 0..1 -> rgba(). */
export function alpha(hex: string, a: number): string {
  const n = parseInt(hex.slice(1), 16);
  return `rgba(${(n >> 16) & 255},${(n >> 8) & 255},${n & 255},${a})`;
}

export function download(filename: string, text: string, type = "text/csv"): void {
  const url = URL.createObjectURL(new Blob([text], { type }));
  const a = h("a", { href: url, download: filename });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}

/** A page's lifetime: timers and listeners registered here stop when the route changes. */
export class PageContext {
  private disposers: (() => void)[] = [];
  alive = true;

  onDispose(fn: () => void): void {
    if (this.alive) this.disposers.push(fn);
    else fn();
  }

  /** Runs fn every ms while the page lives, never two at once; fn returns false to stop. */
  every(ms: number, fn: () => Promise<boolean | void> | boolean | void): void {
    let timer = 0;
    const tick = async () => {
      if (!this.alive) return;
      let more: boolean | void = true;
      try {
        more = await fn();
      } catch (e) {
        console.warn("poll failed", e);
      }
      if (this.alive && more !== false) timer = window.setTimeout(tick, ms);
    };
    timer = window.setTimeout(tick, ms);
    this.onDispose(() => clearTimeout(timer));
  }

  dispose(): void {
    this.alive = false;
    for (const fn of this.disposers.splice(0)) {
      try {
        fn();
      } catch (e) {
        console.warn(e);
      }
    }
  }
}

/** Milliseconds between live refreshes; ?poll=N in the page URL overrides (tests use it). */
export function pollInterval(defaultMs = 2000): number {
  const q = new URLSearchParams(location.search).get("poll");
  const n = q ? Number(q) : NaN;
  return isFinite(n) && n >= 100 ? n : defaultMs;
}
