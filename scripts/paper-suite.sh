#!/usr/bin/env bash
# Runs the paper's experiments (configs/paper/*.json) through socnavd and turns what finished into the
# reproduction ledger. The daemon's data folder lives outside the work tree, so that a later run of this
# script on the same folder resumes the jobs from their checkpoints.
#
#   scripts/paper-suite.sh start  [DATA]   start socnavd on DATA (default /work/data) and submit every spec
#                                          (idempotent: a spec already submitted is not submitted again)
#   scripts/paper-suite.sh status [DATA]   one line per experiment: state, jobs done, ETA
#   scripts/paper-suite.sh report [DATA]   export the finished experiments of configs/paper/*.json (as the
#                                          specs are now) to bench/results/paper/<spec>/, replacing what was
#                                          there, and regenerate docs/reproduction.md from that folder
# Environment: SOCNAV_SUITE_SPECS (which specs `start` submits, default all), SOCNAV_PORT (8090), BUILD_DIR
# (build), SOCNAV_SUITE_BIN (a copy of the binaries the daemon runs, so that rebuilding the tree does not swap
# them under running jobs; default DATA/bin), SOCNAV_SUITE_BLAS (`inherit`, the default: the daemon and its
# workers keep this shell's OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE; `native`: both are removed from the daemon's
# environment, so that OpenBLAS picks the kernels it detects for the processor, as on a machine where neither is
# set. Each training names its kernels in its log and in perf.json's "blas_core").
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
cmd=${1:-status}
data=${2:-/work/data}
port=${SOCNAV_PORT:-8090}
url="http://127.0.0.1:$port"
build=${BUILD_DIR:-build}
bin=${SOCNAV_SUITE_BIN:-$data/bin}
# The order the queue runs them in; SOCNAV_SUITE_SPECS (space-separated names of configs/paper/*.json) submits
# only those.
read -r -a specs <<<"${SOCNAV_SUITE_SPECS:-t1 table2 table1 table3 courteous contact circle}"

case $cmd in
  start)
    blas=()
    case ${SOCNAV_SUITE_BLAS:-inherit} in
      inherit) ;;
      native) blas=(-u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE) ;;
      *) echo "paper-suite: SOCNAV_SUITE_BLAS must be inherit or native, not \"$SOCNAV_SUITE_BLAS\"" >&2; exit 2 ;;
    esac
    mkdir -p "$data" "$bin"
    if ! curl -fsS "$url/healthz" >/dev/null 2>&1; then
      cp "$build/server/socnavd" "$build/worker/socnav-worker" "$bin/"
      setsid nohup env "${blas[@]}" "$bin/socnavd" --listen "127.0.0.1:$port" --data "$data" --worker "$bin/socnav-worker" \
        --models "$root/models" --max-parallel 2 --lease-timeout 120 --quiet >>"$data/socnavd.out" 2>&1 &
      for _ in $(seq 1 100); do curl -fsS "$url/healthz" >/dev/null 2>&1 && break; sleep 0.2; done
      curl -fsS "$url/healthz" >/dev/null || { echo "paper-suite: socnavd did not come up ($data/socnavd.out)"; exit 1; }
      echo "paper-suite: socnavd on $url, data $data"
    fi
    # A spec whose name an experiment already carries (and that did not fail or get cancelled) is running or
    # done: not submitted again.
    have=$(curl -fsS "$url/v1/experiments?limit=100" | node -e '
      let s = ""; process.stdin.on("data", (d) => (s += d)).on("end", () => {
        for (const e of JSON.parse(s).items ?? []) if (!["failed", "cancelled"].includes(e.status)) console.log(e.name);
      });')
    for s in "${specs[@]}"; do
      name=$(node -e 'console.log(JSON.parse(require("fs").readFileSync(process.argv[1], "utf8")).name)' "configs/paper/$s.json")
      if grep -qxF "$name" <<<"$have"; then
        echo "paper-suite: $s already submitted"
        continue
      fi
      key="paper-$s-$(sha256sum "configs/paper/$s.json" | cut -c1-16)"
      reply=$(curl -sS -X POST "$url/v1/experiments" -H 'Content-Type: application/json' \
        -H "Idempotency-Key: $key" --data-binary @"configs/paper/$s.json")
      echo "paper-suite: $s -> $(printf '%s' "$reply" | sed -n 's/.*"id":"\(exp-[0-9]*\)".*/\1/p' | head -n1)"
    done
    ;;
  status)
    curl -fsS "$url/v1/experiments?limit=100" | node -e '
      let s = ""; process.stdin.on("data", (d) => (s += d)).on("end", () => {
        for (const e of JSON.parse(s).items ?? []) {
          const c = e.job_counts ?? {};
          const done = (c.succeeded ?? 0) + (c.failed ?? 0) + (c.cancelled ?? 0);
          const total = Object.values(c).reduce((a, b) => a + b, 0);
          console.log(`${e.id} ${e.status} ${done}/${total} jobs, eta ${Math.round((e.eta_seconds ?? 0) / 60)} min: ${e.name}`);
        }
      });'
    ;;
  report)
    # Every experiment of DATA is exported to a scratch folder. One that carries the name of a spec in
    # configs/paper/ as it is now and is finished (every results row complete) replaces
    # bench/results/paper/<spec>/; of several with one name the newest wins. Experiments of other specs or of
    # older versions of them stay out, and so does one that evaluates a committed model (models/) trained at
    # another budget than t1.json's T1. Reads only the exported files: the daemon need not be running.
    scratch=$(mktemp -d)
    trap 'rm -rf "$scratch"' EXIT
    "$build/server/socnav-report" --data "$data" --all --export "$scratch" >/dev/null
    mkdir -p bench/results/paper
    node - "$scratch" <<'NODE' | while read -r spec dir; do
const fs = require("fs"), path = require("path");
const read = (f) => JSON.parse(fs.readFileSync(f, "utf8"));
const scratch = process.argv[2];
const budget = read("configs/paper/t1.json").policies.find((p) => p.train).train.env_steps;
const exported = fs.readdirSync(scratch).filter((d) => d.startsWith("exp-")).sort();
for (const f of fs.readdirSync("configs/paper").filter((f) => f.endsWith(".json")).sort()) {
  const spec = path.basename(f, ".json"), name = read(path.join("configs/paper", f)).name;
  let best = null;
  for (const id of exported) {
    const s = read(path.join(scratch, id, "spec.json"));
    if (s.name !== name) continue;
    const other = (s.policies ?? []).filter((p) => p.model && p.model_info && p.model_info.env_steps != budget);
    const rows = read(path.join(scratch, id, "results.json")).rows ?? [];
    if (other.length) {
      const what = other.map((p) => `models/${p.model} (${p.model_info.env_steps} env steps)`).join(", ");
      console.error(`paper-suite: ${spec}: ${id} evaluates ${what}, not this budget's; not exported`);
    } else if (!rows.length || !rows.every((r) => r.complete)) {
      console.error(`paper-suite: ${spec}: ${id} has not finished; not exported`);
    } else {
      best = id;
    }
  }
  if (best) console.log(spec, path.join(scratch, best));
}
NODE
      rm -rf "bench/results/paper/$spec"
      cp -r "$dir" "bench/results/paper/$spec"
      echo "paper-suite: $spec <- $(basename "$dir")"
    done
    "$build/server/socnav-report" --exported bench/results/paper --out docs/reproduction.md \
      --json "$build/reproduction.json" --note "Scope: the paper suite at the TF-Agents reading of the \
training budget (800,000 environment steps, 200,000 updates of batch 256 on 2 x 256; docs/reproduction-method.md, \
\"The training budget\"): the finished experiments of configs/paper/*.json as the specs are now. A cell or claim \
whose experiment has not finished yet is missing or not yet run. The ledger of the environment-steps reading, \
complete, is [reproduction-env-steps.md](reproduction-env-steps.md). How ROS-NAV's pedestrian collisions happen \
(nine in ten with the robot at rest: a frozen robot walked into, where the paper's timed out), the context of \
claim 3's timeouts: [bench/results/ros-nav-anatomy](../bench/results/ros-nav-anatomy/README.md). Each training's \
wall time and BLAS kernels (which set its floating-point sums) are in trainings.json beside its experiment's results \
in bench/results/paper/."
    echo "paper-suite: docs/reproduction.md regenerated from bench/results/paper"
    ;;
  *)
    echo "usage: scripts/paper-suite.sh start|status|report [DATA]" >&2
    exit 2
    ;;
esac
