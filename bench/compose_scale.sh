#!/usr/bin/env bash
# Scale-out on the compose cluster (docker-compose.yml, already up): the same experiment (T1, 4 seeds of
# STEPS environment steps each, plus one evaluation per seed) with 1 and then 2 compute nodes accepting jobs. Prints one JSON object: per node count the wall-clock from submit to success, and which
# node ran each job for how long.
#   bash bench/compose_scale.sh [STEPS] [PORT]       (defaults 20000, 8080; DOCKER_HOST as for compose)
set -euo pipefail
cd "$(dirname "$0")/.."
steps=${1:-20000}
port=${2:-${SOCNAV_PORT:-8080}}
url=http://127.0.0.1:$port
compose=${COMPOSE:-/usr/bin/docker-compose}
# T1 as configs/paper/t1.json trains it (WALLS-A+B+F, 3 pedestrians of the paper's profile, 4 environments),
# shortened to STEPS, and one evaluation per seed on the validation layout WALLS-C.
spec() {
  cat <<JSON
{"name": "scale-out: T1 x 4 seeds, $steps steps, $1 node(s) [$(date +%s)]",
 "policies": [{"name": "T1", "train": {"set": "T1", "pedestrians": 3, "env_steps": $steps, "num_envs": 4,
               "seeds": [1, 2, 3, 4], "eval_every": 0, "eval_episodes": 0, "checkpoint_every": 5000,
               "env": {"pedestrians": {"profile": "paper"}}}}],
 "evaluate": {"layouts": {"WALLS-C": [3]}, "runs": 1, "episodes": 20, "env": {"pedestrians": {"profile": "paper"}}}}
JSON
}
run() {
  local nodes=$1
  if ((nodes == 1)); then
    "$compose" exec -T slurmctld scontrol update NodeName=node2 State=DRAIN Reason=scale-bench >/dev/null
  else
    "$compose" exec -T slurmctld scontrol update NodeName=node2 State=RESUME >/dev/null 2>&1 || true
  fi
  local t0 exp status
  t0=$(date +%s.%N)
  exp=$(spec "$nodes" | curl -sf -X POST "$url/v1/experiments" -H 'Content-Type: application/json' -d @- | python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
  [[ -n $exp ]] || { echo "compose_scale: the submit was refused" >&2; exit 1; }
  while :; do
    status=$(curl -sf "$url/v1/experiments/$exp" | python3 -c 'import json,sys; print(json.load(sys.stdin)["status"])')
    [[ $status == succeeded || $status == failed || $status == cancelled ]] && break
    sleep 2
  done
  local t1
  t1=$(date +%s.%N)
  curl -sf "$url/v1/experiments/$exp" | python3 -c '
import json, sys, urllib.request
url, nodes, status, wall = sys.argv[1], int(sys.argv[2]), sys.argv[3], float(sys.argv[4])
e = json.load(sys.stdin)
jobs = []
for b in e["jobs"]:
    j = json.load(urllib.request.urlopen(url + "/v1/jobs/" + b["id"]))
    s = j.get("slurm") or [{}]
    jobs.append({"id": j["id"], "kind": j["kind"], "node": s[-1].get("node"), "attempts": j["attempts"],
                 "started_at": j.get("started_at"), "finished_at": j.get("finished_at")})
print(json.dumps({"nodes": nodes, "experiment": e["id"], "status": status, "wall_s": round(wall, 1), "jobs": jobs}))
' "$url" "$nodes" "$status" "$(echo "$t1 - $t0" | bc)"
}
# Both nodes up and idle (a node stopped by scripts/compose-test.sh comes back with ReturnToService=2).
"$compose" up -d node1 node2 >/dev/null 2>&1
for _ in $(seq 120); do
  [[ $("$compose" exec -T slurmctld sinfo -h -N -o '%N %T' | grep -c ' idle') == 2 ]] && break
  "$compose" exec -T slurmctld scontrol update NodeName=node1,node2 State=RESUME >/dev/null 2>&1 || true
  sleep 1
done
one=$(run 1)
two=$(run 2)
python3 -c '
import json, sys
a, b = json.loads(sys.argv[1]), json.loads(sys.argv[2])
print(json.dumps({"benchmark": "compose_scale", "machine": sys.argv[3], "env_steps": int(sys.argv[4]),
                  "runs": [a, b], "speedup": round(a["wall_s"] / b["wall_s"], 2)}, indent=1))
' "$one" "$two" "$(nproc) cores, $(uname -n)" "$steps"
