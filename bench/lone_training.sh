#!/usr/bin/env bash
# lone_training: one training job alone on the machine, on one lane and on two (the fused SAC engine's two
# critics side by side, what a job gets when it is the only one running), one after the other, the same spec
# and seed. Prints the wall-clock of each, their ratio, and whether the two exported policies are the same
# bytes (they must be: the second lane changes the timing, not the arithmetic).
#
#   bench/lone_training.sh [--json] [--steps N] [SPEC]     (default configs/sac_t1_bench.json, its own steps)
#
# Run it on an otherwise idle machine: with other work on the cores the second lane has nothing to run on.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
json=0
steps=""
spec="$root/configs/sac_t1_bench.json"
while [ $# -gt 0 ]; do
  case $1 in
    --json) json=1 ;;
    --steps) steps=$2; shift ;;
    -*) echo "usage: bench/lone_training.sh [--json] [--steps N] [SPEC]" >&2; exit 2 ;;
    *) spec=$1 ;;
  esac
  shift
done
worker=${BUILD_DIR:-$root/build}/worker/socnav-worker
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# The spec, with --steps if given (checkpoints and evaluations kept at the spec's own spacing).
node -e '
  const fs = require("fs");
  const s = JSON.parse(fs.readFileSync(process.argv[1], "utf8"));
  if (process.argv[2]) s.env_steps = Number(process.argv[2]);
  fs.writeFileSync(process.argv[3], JSON.stringify(s));' "$spec" "$steps" "$tmp/spec.json"
declare -A secs
for cpus in 1 2; do
  start=$(date +%s.%N)
  "$worker" train "$tmp/spec.json" --out "$tmp/cpus$cpus" --cpus "$cpus" 2>"$tmp/cpus$cpus.err" ||
    { cat "$tmp/cpus$cpus.err" >&2; exit 1; }
  secs[$cpus]=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { printf "%.3f", b - a }')
done
same=false
cmp -s "$tmp/cpus1/policy.json" "$tmp/cpus2/policy.json" && same=true
load=$(cut -d' ' -f1-3 /proc/loadavg)
ratio=$(awk -v a="${secs[1]}" -v b="${secs[2]}" 'BEGIN { printf "%.3f", b / a }')
if [ $json = 1 ]; then
  printf '{"benchmark": "lone_training", "spec": "%s", "env_steps": %s, "cores": %s, "load_average_after": "%s",\n' \
    "${spec#"$root"/}" "$(node -e 'console.log(JSON.parse(require("fs").readFileSync(process.argv[1])).env_steps)' "$tmp/spec.json")" \
    "$(nproc)" "$load"
  printf ' "seconds_one_lane": %.1f, "seconds_two_lanes": %.1f, "two_over_one": %s, "same_policy_bytes": %s}\n' \
    "${secs[1]}" "${secs[2]}" "$ratio" "$same"
else
  printf 'one lane %.1f s, two lanes %.1f s (%sx), same policy.json: %s; load average after: %s\n' \
    "${secs[1]}" "${secs[2]}" "$ratio" "$same" "$load"
fi
