// Top-down drawing of a layout on a canvas, shared by the gallery and the replay. World y points up.
import type { Area, Layout } from "./api";

export interface View {
  ctx: CanvasRenderingContext2D;
  /** Pixels per metre. */
  scale: number;
  /** World -> canvas pixel (CSS pixels; the context is pre-scaled by devicePixelRatio). */
  px(x: number, y: number): [number, number];
}

export const kColours = {
  wall: "#3b4252",
  floor: "#fbfbf8",
  grid: "#eceae4",
  start: "#2e9d5b",
  goal: "#d1495b",
  pedStart: "#7b6cd9",
  pedEnd: "#c89f1e",
  robot: "#1f6fd1",
  lidar: "rgba(231, 76, 60, 0.28)",
  path: "#7fa7d9",
  waypoint: "#0b4fa8",
  ped: "#6c757d",
  ring: "rgba(108,117,125,0.45)",
  ringLit: "#ff7b00",
};

/** Sizes the canvas for its CSS box at the device pixel ratio and fits the world bounds with a margin. */
export function makeView(canvas: HTMLCanvasElement, world: { min: [number, number]; max: [number, number] }, cssWidth: number, cssHeight?: number): View {
  const w = world.max[0] - world.min[0] || 1;
  const hgt = world.max[1] - world.min[1] || 1;
  const margin = 8;
  const height = cssHeight ?? Math.round((cssWidth - 2 * margin) * (hgt / w) + 2 * margin);
  const dpr = window.devicePixelRatio || 1;
  canvas.style.width = `${cssWidth}px`;
  canvas.style.height = `${height}px`;
  canvas.width = Math.round(cssWidth * dpr);
  canvas.height = Math.round(height * dpr);
  const ctx = canvas.getContext("2d")!;
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  const scale = Math.min((cssWidth - 2 * margin) / w, (height - 2 * margin) / hgt);
  const ox = (cssWidth - scale * w) / 2;
  const oy = (height - scale * hgt) / 2;
  return {
    ctx,
    scale,
    px: (x, y) => [ox + (x - world.min[0]) * scale, height - oy - (y - world.min[1]) * scale],
  };
}

export function circle(v: View, c: [number, number], r: number, fill: string | null, stroke: string | null, lineWidth = 1): void {
  const [x, y] = v.px(c[0], c[1]);
  v.ctx.beginPath();
  v.ctx.arc(x, y, Math.max(0.5, r * v.scale), 0, Math.PI * 2);
  if (fill) {
    v.ctx.fillStyle = fill;
    v.ctx.fill();
  }
  if (stroke) {
    v.ctx.strokeStyle = stroke;
    v.ctx.lineWidth = lineWidth;
    v.ctx.stroke();
  }
}

export function polyline(v: View, pts: [number, number][], stroke: string, width: number, dash: number[] = []): void {
  if (pts.length < 2) return;
  const c = v.ctx;
  c.beginPath();
  pts.forEach(([x, y], i) => {
    const [a, b] = v.px(x, y);
    if (i) c.lineTo(a, b);
    else c.moveTo(a, b);
  });
  c.setLineDash(dash);
  c.strokeStyle = stroke;
  c.lineWidth = width;
  c.stroke();
  c.setLineDash([]);
}

function area(v: View, a: Area, colour: string, label?: string): void {
  circle(v, a.centre, a.radius, colour + "22", colour, 1.5);
  if (label) {
    const [x, y] = v.px(a.centre[0], a.centre[1]);
    v.ctx.fillStyle = colour;
    v.ctx.font = "bold 11px system-ui, sans-serif";
    v.ctx.textAlign = "center";
    v.ctx.textBaseline = "middle";
    v.ctx.fillText(label, x, y);
  }
}

/** Floor, 1 m grid, obstacles; with areas = true also robot start/goal and pedestrian start/end areas. */
export function drawLayout(v: View, layout: Layout, areas: boolean): void {
  const c = v.ctx;
  const { min, max } = layout.world;
  const [x0, y0] = v.px(min[0], max[1]);
  const [x1, y1] = v.px(max[0], min[1]);
  c.fillStyle = kColours.floor;
  c.fillRect(x0, y0, x1 - x0, y1 - y0);
  c.strokeStyle = kColours.grid;
  c.lineWidth = 1;
  c.beginPath();
  for (let x = Math.ceil(min[0]); x <= max[0]; x++) {
    const [a] = v.px(x, 0);
    c.moveTo(a, y0);
    c.lineTo(a, y1);
  }
  for (let y = Math.ceil(min[1]); y <= max[1]; y++) {
    const [, b] = v.px(0, y);
    c.moveTo(x0, b);
    c.lineTo(x1, b);
  }
  c.stroke();
  c.strokeStyle = "#c9c6bd";
  c.strokeRect(x0, y0, x1 - x0, y1 - y0);

  c.fillStyle = kColours.wall;
  for (const poly of layout.obstacles) {
    if (poly.length < 2) continue;
    c.beginPath();
    poly.forEach(([x, y], i) => {
      const [a, b] = v.px(x, y);
      if (i) c.lineTo(a, b);
      else c.moveTo(a, b);
    });
    c.closePath();
    c.fill();
  }
  if (!areas) return;
  for (const a of layout.pedestrian_starts ?? []) area(v, a, kColours.pedStart);
  for (const a of layout.pedestrian_ends ?? []) area(v, a, kColours.pedEnd);
  (layout.robot_routes ?? []).forEach((r, i) => {
    const n = layout.robot_routes.length > 1 ? String(i + 1) : "";
    area(v, r.start, kColours.start, "S" + n);
    area(v, r.goal, kColours.goal, "G" + n);
  });
}
