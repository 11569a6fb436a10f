// Episode replay: a top-down animation of a recorded episode (socnav-episode/1) over its layout.
import { api, Episode, EpisodeFrame, Layout } from "../api";
import { View, circle, drawLayout, kColours, makeView, polyline } from "../draw";
import { probe } from "../probe";
import { PageContext, errorBox, fmtNum, h } from "../util";
import { layoutGeometry } from "./layouts";

const kSpeeds = [0.25, 0.5, 1, 2, 4, 8];
const kGoalRadius = 0.5; // success within 0.5 m of the goal (PAPER.md)

const kOutcome: Record<string, string> = {
  success: "success",
  pedestrian_collision: "pedestrian collision",
  obstacle_collision: "obstacle collision",
  timeout: "timeout",
};

/** Pedestrians whose personal space the robot is in at this frame. */
export function overlapped(ep: Episode, f: EpisodeFrame): boolean[] {
  const reach = ep.robot_radius + ep.pedestrian_radius + ep.personal_space;
  return f.pedestrians.map(([x, y]) => Math.hypot(x - f.robot[0], y - f.robot[1]) < reach);
}

class Replayer {
  private view!: View;
  private background!: HTMLCanvasElement;
  private frame = 0;
  private pos = 0; // fractional frame while playing
  private playing = false;
  private speed = 1;
  private last = 0;
  private raf = 0;
  private returns: number[];

  constructor(
    private ep: Episode,
    private layout: Layout,
    private canvas: HTMLCanvasElement,
    private ui: { play: HTMLButtonElement; scrub: HTMLInputElement; label: HTMLElement; state: HTMLElement },
  ) {
    let acc = 0;
    this.returns = ep.frames.map((f) => (acc += f.reward ?? 0));
  }

  layoutFor(width: number): void {
    this.view = makeView(this.canvas, this.layout.world, width);
    // The static layout is drawn once, off screen, and copied under every frame.
    this.background = document.createElement("canvas");
    this.background.width = this.canvas.width;
    this.background.height = this.canvas.height;
    const bctx = this.background.getContext("2d")!;
    const dpr = window.devicePixelRatio || 1;
    bctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    const bview: View = { ...this.view, ctx: bctx };
    drawLayout(bview, this.layout, false);
    polyline(bview, this.ep.path, kColours.path, 2, [6, 4]);
    circle(bview, this.ep.goal, kGoalRadius, "rgba(209,73,91,0.12)", kColours.goal, 1.5);
    circle(bview, this.ep.goal, 0.06, kColours.goal, null);
    this.draw();
  }

  get frames(): number {
    return this.ep.frames.length;
  }

  seek(i: number): void {
    this.frame = Math.max(0, Math.min(this.frames - 1, Math.round(i)));
    this.pos = this.frame;
    this.draw();
  }

  setSpeed(s: number): void {
    this.speed = s;
  }

  toggle(): void {
    if (this.playing) this.pause();
    else this.play();
  }

  play(): void {
    if (this.frames < 2) return;
    if (this.frame >= this.frames - 1) this.seek(0);
    this.playing = true;
    this.last = performance.now();
    this.ui.play.textContent = "❚❚ Pause";
    cancelAnimationFrame(this.raf);
    this.raf = requestAnimationFrame(this.tick);
    this.publish();
  }

  pause(): void {
    this.playing = false;
    cancelAnimationFrame(this.raf);
    this.ui.play.textContent = "▶ Play";
    this.publish();
  }

  destroy(): void {
    this.playing = false;
    cancelAnimationFrame(this.raf);
  }

  private tick = (now: number) => {
    if (!this.playing) return;
    const dt = Math.min(0.25, (now - this.last) / 1000);
    this.last = now;
    this.pos += (dt * this.speed) / (this.ep.dt || 0.25);
    const next = Math.min(this.frames - 1, Math.floor(this.pos));
    if (next !== this.frame) {
      this.frame = next;
      this.draw();
    }
    if (this.frame >= this.frames - 1) {
      this.pause();
      return;
    }
    this.raf = requestAnimationFrame(this.tick);
  };

  private publish(): void {
    probe.replay = { frame: this.frame, frames: this.frames, playing: this.playing, outcome: this.ep.outcome };
    this.canvas.dataset.frame = String(this.frame);
  }

  draw(): void {
    const ep = this.ep;
    const v = this.view;
    const c = v.ctx;
    const f = ep.frames[this.frame];
    c.save();
    c.setTransform(1, 0, 0, 1, 0, 0);
    c.drawImage(this.background, 0, 0);
    c.restore();
    if (!f) return;
    const [rx, ry, th] = f.robot;

    // Trails: the robot's whole way so far, pedestrians' last two seconds.
    polyline(v, ep.frames.slice(0, this.frame + 1).map((g) => [g.robot[0], g.robot[1]]), "rgba(31,111,209,0.55)", 1.5);
    const tail = Math.max(0, this.frame - Math.round(2 / (ep.dt || 0.25)));
    for (let p = 0; p < f.pedestrians.length; p++) {
      polyline(v, ep.frames.slice(tail, this.frame + 1).map((g) => g.pedestrians[p]).filter(Boolean), "rgba(108,117,125,0.35)", 1);
    }

    // Lidar rays in the robot frame: beam i at -fov/2 + i * fov / (beams - 1) from the heading.
    const beams = f.lidar?.length ?? 0;
    if (beams) {
      const fov = ep.lidar.fov;
      const step = beams > 1 ? fov / (beams - 1) : 0;
      const [ox, oy] = v.px(rx, ry);
      c.beginPath();
      const hits: [number, number][] = [];
      for (let i = 0; i < beams; i++) {
        const r = Math.min(f.lidar[i], ep.lidar.range);
        const a = th - fov / 2 + i * step;
        const [ex, ey] = v.px(rx + r * Math.cos(a), ry + r * Math.sin(a));
        c.moveTo(ox, oy);
        c.lineTo(ex, ey);
        if (f.lidar[i] < ep.lidar.range - 1e-6) hits.push([ex, ey]);
      }
      c.strokeStyle = kColours.lidar;
      c.lineWidth = 1;
      c.stroke();
      c.fillStyle = "rgba(231,76,60,0.8)";
      for (const [x, y] of hits) c.fillRect(x - 1.2, y - 1.2, 2.4, 2.4);
    }

    // Current reference waypoints.
    if (f.waypoints?.length) {
      polyline(v, [[rx, ry], ...f.waypoints], "rgba(11,79,168,0.5)", 1.5);
      f.waypoints.forEach((w, i) => circle(v, w, i === 0 ? 0.12 : 0.08, kColours.waypoint, null));
    }

    // Pedestrians with personal-space rings; a ring lights up while the robot is inside it.
    const lit = overlapped(ep, f);
    f.pedestrians.forEach((p, i) => {
      circle(v, p, ep.pedestrian_radius + ep.personal_space, lit[i] ? "rgba(255,123,0,0.25)" : null, lit[i] ? kColours.ringLit : kColours.ring, lit[i] ? 2.5 : 1);
      circle(v, p, ep.pedestrian_radius, kColours.ped, null);
    });

    // Robot and heading.
    circle(v, [rx, ry], ep.robot_radius, kColours.robot, "#0d3b75", 1.5);
    const hr = Math.max(ep.robot_radius * 2.2, 0.4);
    polyline(v, [[rx, ry], [rx + hr * Math.cos(th), ry + hr * Math.sin(th)]], "#0d3b75", 2.5);

    const last = this.frame === this.frames - 1;
    if (last) {
      const text = kOutcome[ep.outcome] ?? ep.outcome;
      c.font = "bold 18px system-ui, sans-serif";
      c.textAlign = "left";
      c.textBaseline = "top";
      const w = c.measureText(text).width + 16;
      c.fillStyle = ep.outcome === "success" ? "rgba(46,157,91,0.9)" : "rgba(209,73,91,0.9)";
      c.fillRect(12, 12, w, 28);
      c.fillStyle = "#fff";
      c.fillText(text, 20, 17);
    }

    const nLit = lit.filter(Boolean).length;
    this.ui.scrub.value = String(this.frame);
    this.ui.label.textContent = `frame ${this.frame + 1} / ${this.frames} · t = ${fmtNum(f.t, 2)} s`;
    this.ui.state.textContent =
      `v ${fmtNum(f.v, 2)} m/s · w ${fmtNum(f.w, 2)} rad/s · reward ${fmtNum(f.reward, 3)} · return ${fmtNum(this.returns[this.frame], 3)}` +
      (nLit ? ` · inside ${nLit} personal space${nLit > 1 ? "s" : ""}` : "");
    this.publish();
  }
}

export async function renderReplay(root: HTMLElement, ctx: PageContext, id: string): Promise<void> {
  const q = new URLSearchParams(location.hash.split("?")[1] ?? "");
  const exp = q.get("exp");
  root.append(h("p", { class: "crumbs" },
    exp ? h("a", { href: `#/experiments/${encodeURIComponent(exp)}` }, exp) : h("a", { href: "#/" }, "Experiments"), " / episode ", id));
  let ep: Episode;
  let layout: Layout;
  try {
    ep = await api.episode(id);
    layout = await layoutGeometry(ep.layout);
  } catch (e) {
    root.append(errorBox(e));
    return;
  }
  if (!ctx.alive) return;

  const play = h("button", { class: "play" }, "▶ Play");
  const scrub = h("input", { type: "range", min: 0, max: Math.max(0, ep.frames.length - 1), value: 0, step: 1, class: "scrub" });
  const speed = h("select", { class: "speed", title: "playback speed" },
    ...kSpeeds.map((s) => h("option", { value: s, selected: s === 1 }, `${s}×`)));
  const label = h("span", { class: "mono small" });
  const state = h("div", { class: "mono small muted" });
  const canvas = h("canvas", { id: "replay", tabindex: 0 });
  const outcome = h("span", { class: `badge out-${ep.outcome}` }, kOutcome[ep.outcome] ?? ep.outcome);

  root.append(
    h("div", { class: "page-head" }, h("h1", null, `Episode ${id}`), outcome),
    h("p", { class: "small" },
      `${ep.layout} · seed ${ep.seed} · ${ep.frames[0]?.pedestrians.length ?? 0} pedestrians · ${ep.steps} steps of ${ep.dt} s · PSO ${fmtNum(ep.pso, 2)} cm · lidar ${ep.lidar.beams} beams, ${(ep.lidar.fov * 180 / Math.PI).toFixed(0)}°, ${ep.lidar.range} m`),
    h("div", { class: "controls" }, play, scrub, speed, label),
    canvas,
    state,
    h("div", { class: "map-key small muted" },
      "blue: robot, heading and trail · dashed: global path · dark dots: current waypoints · red: lidar rays · grey: pedestrians, ring = personal space (orange while the robot is inside it)"),
  );
  if (!ep.frames.length) {
    root.append(h("p", { class: "muted" }, "This episode has no frames."));
    return;
  }

  const r = new Replayer(ep, layout, canvas, { play, scrub, label, state });
  r.layoutFor(Math.min(760, Math.max(320, root.clientWidth - 16)));
  ctx.onDispose(() => r.destroy());
  play.addEventListener("click", () => r.toggle());
  scrub.addEventListener("input", () => {
    r.pause();
    r.seek(Number(scrub.value));
  });
  speed.addEventListener("change", () => r.setSpeed(Number(speed.value)));
  const keys = (e: KeyboardEvent) => {
    if (e.target instanceof HTMLInputElement || e.target instanceof HTMLSelectElement) return;
    if (e.key === " ") {
      e.preventDefault();
      r.toggle();
    } else if (e.key === "ArrowRight" || e.key === "ArrowLeft") {
      r.pause();
      r.seek(Number(scrub.value) + (e.key === "ArrowRight" ? 1 : -1));
    }
  };
  window.addEventListener("keydown", keys);
  ctx.onDispose(() => window.removeEventListener("keydown", keys));
  if (q.get("autoplay") !== "0") r.play();
}
