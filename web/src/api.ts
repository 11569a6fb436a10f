// Client for the socnav REST API (docs/api.md). The dashboard talks to nothing else.
// Every call is relative to the page origin; errors are RFC 9457 problem+json and surface as ApiError.

export type ExperimentStatus = "queued" | "running" | "succeeded" | "failed" | "cancelled";
export type JobState = "pending" | "queued" | "running" | "succeeded" | "failed" | "cancelled";

export interface Job {
  id: string;
  kind: "train" | "eval" | string;
  policy: string;
  seed?: number | null;
  layout?: string | null;
  pedestrians?: number | null;
  state: JobState;
  attempts: number;
  progress: number;
  depends_on?: string[];
  /** socnavd extras: the worker's last progress line ("retrying after: ..."), attempts lost to crashes. */
  message?: string;
  failures?: number;
}

export interface JobDetail extends Job {
  spec?: unknown;
  started_at?: string | null;
  finished_at?: string | null;
  error?: string | null;
  artifacts?: { name: string; url: string; bytes: number }[];
}

export interface Experiment {
  id: string;
  name: string;
  status: ExperimentStatus;
  created_at: string;
  progress: number;
  eta_seconds?: number | null;
  /** Not in docs/api.md but sent by socnavd: jobs per state, start and end of the experiment. */
  job_counts?: Record<string, number>;
  started_at?: string | null;
  finished_at?: string | null;
  spec?: unknown;
  jobs?: Job[];
}

export interface ExperimentPage {
  items: Experiment[];
  next_cursor: string | null;
}

export interface ResultRow {
  policy: string;
  layout: string;
  pedestrians: number;
  runs: number;
  episodes: number;
  seeds?: number[];
  /** null while the cell's evaluation jobs have not finished (complete: false). */
  S: number | null;
  C: number | null;
  PC: number | null;
  OC: number | null;
  TO: number | null;
  PSO: number | null;
  complete?: boolean;
  jobs_done?: number;
  jobs_total?: number;
  /** Episodes of the cell drawn again because their first draw could not be set up (docs/jobs.md). */
  redrawn?: number;
  S_ci?: [number, number];
  path_length?: number;
  time_to_goal?: number;
  episodes_recorded?: string[];
  /** The pedestrian profile of the evaluation ("paper" or "courteous"), and of the training (null: not trained). */
  profile?: string;
  train_profile?: string | null;
  [key: string]: unknown;
}

/** S (%) over the procedural layouts of one family (docs/api.md, "families"). */
export interface LayoutFamily {
  policy: string;
  family: string;
  pedestrians: number;
  cells: number;
  S: { layouts: number; mean: number | null; median: number | null; q25: number | null; q75: number | null;
       p10: number | null; worst_decile_mean: number | null; min: number | null };
}

export interface Results {
  experiment: string;
  /** The pedestrian profile the experiment was evaluated under. */
  profile?: string;
  rows: ResultRow[];
  /** Procedural layouts evaluated as a family (absent from daemons that predate it). */
  families?: LayoutFamily[];
}

/** One point: [env_step, value, wall_time]. */
export type CurvePoint = [number, number, number];

export interface CurveSeries {
  policy: string;
  /** null for a job without a seed. */
  seed: number | null;
  job: string;
  name: string;
  points: CurvePoint[];
}

export interface Curves {
  experiment: string;
  series: CurveSeries[];
}

export interface LayoutSummary {
  name: string;
  description?: string;
  default_pedestrians?: number;
  max_pedestrians?: number;
  test?: boolean;
}

export interface Area {
  centre: [number, number];
  radius: number;
}

export interface Layout {
  name: string;
  description?: string;
  world: { min: [number, number]; max: [number, number] };
  obstacles: [number, number][][];
  robot_routes: { start: Area; goal: Area }[];
  pedestrian_starts: Area[];
  pedestrian_ends: Area[];
  default_pedestrians?: number;
  max_pedestrians?: number;
}

export interface EpisodeFrame {
  t: number;
  robot: [number, number, number];
  v: number;
  w: number;
  pedestrians: [number, number][];
  lidar: number[];
  waypoints: [number, number][];
  reward: number;
}

export interface Episode {
  format: string;
  layout: string;
  /** A string when the seed does not fit a double exactly. */
  seed: number | string;
  dt: number;
  robot_radius: number;
  pedestrian_radius: number;
  personal_space: number;
  lidar: { beams: number; fov: number; range: number };
  goal: [number, number];
  path: [number, number][];
  outcome: "success" | "pedestrian_collision" | "obstacle_collision" | "timeout" | string;
  steps: number;
  pso: number;
  frames: EpisodeFrame[];
}

export class ApiError extends Error {
  constructor(
    public status: number,
    public title: string,
    public detail: string,
  ) {
    super(`${status} ${title}${detail ? ": " + detail : ""}`);
  }
}

async function failure(res: Response): Promise<ApiError> {
  let title = res.statusText || "error";
  let detail = "";
  try {
    const text = await res.text();
    try {
      const p = JSON.parse(text);
      title = p.title ?? title;
      detail = p.detail ?? "";
      if (Array.isArray(p.errors) && p.errors.length) {
        detail += " " + p.errors.map((e: { field: string; message: string }) => `${e.field}: ${e.message}`).join("; ");
      }
    } catch {
      detail = text.slice(0, 300);
    }
  } catch {
    /* body unreadable: keep the status line */
  }
  return new ApiError(res.status, title, detail.trim());
}

export async function getJson<T>(path: string, signal?: AbortSignal): Promise<T> {
  const res = await fetch(path, { headers: { Accept: "application/json" }, signal });
  if (!res.ok) throw await failure(res);
  return (await res.json()) as T;
}

export async function getText(path: string, accept = "text/plain", signal?: AbortSignal): Promise<string> {
  const res = await fetch(path, { headers: { Accept: accept }, signal });
  if (!res.ok) throw await failure(res);
  return res.text();
}

/** Mutating calls carry the bearer token the user saved (if any); reads stay open. */
export async function post<T>(path: string, body?: unknown): Promise<T | null> {
  const headers: Record<string, string> = { Accept: "application/json" };
  const token = localStorage.getItem("socnav.token");
  if (token) headers.Authorization = `Bearer ${token}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const res = await fetch(path, {
    method: "POST",
    headers,
    body: body === undefined ? undefined : JSON.stringify(body),
  });
  if (!res.ok) throw await failure(res);
  const text = await res.text();
  return text ? (JSON.parse(text) as T) : null;
}

const enc = encodeURIComponent;

export const api = {
  experiments: (cursor?: string | null, limit = 50) =>
    getJson<ExperimentPage>(`/v1/experiments?limit=${limit}${cursor ? `&cursor=${enc(cursor)}` : ""}`),
  experiment: (id: string) => getJson<Experiment>(`/v1/experiments/${enc(id)}`),
  results: (id: string) => getJson<Results>(`/v1/experiments/${enc(id)}/results`),
  resultsCsv: (id: string) => getText(`/v1/experiments/${enc(id)}/results`, "text/csv"),
  curves: (id: string, points = 500) => getJson<Curves>(`/v1/experiments/${enc(id)}/curves?points=${points}`),
  cancel: (id: string) => post<Experiment>(`/v1/experiments/${enc(id)}/cancel`),
  job: (id: string) => getJson<JobDetail>(`/v1/jobs/${enc(id)}`),
  jobLog: (id: string) => getText(`/v1/jobs/${enc(id)}/log`),
  layouts: () => getJson<{ items: LayoutSummary[] }>(`/v1/layouts`),
  layout: (name: string) => getJson<Layout>(`/v1/layouts/${enc(name)}`),
  episode: async (id: string) => {
    // Episode seeds are 64-bit: keep a seed beyond 2^53 as its exact digits (JSON.parse source access).
    const text = await getText(`/v1/episodes/${enc(id)}`, "application/json");
    const reviver = (key: string, value: unknown, context?: { source?: string }) =>
      key === "seed" && typeof value === "number" && !Number.isSafeInteger(value) && context?.source ? context.source : value;
    return JSON.parse(text, reviver as (k: string, v: unknown) => unknown) as Episode;
  },
};
