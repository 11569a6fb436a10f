#!/usr/bin/env bash
# End-to-end test of docker-compose.yml on a private Docker daemon: build the image from the host build,
# bring the cluster up, submit the demo experiment through the published port, check that its jobs ran as
# Slurm jobs on the compute nodes, stop the node that runs the training mid-way and see the job finish on
# the other node, bring everything down, and leave the host as it was (the private dockerd's folders,
# iptables rules, docker0/compose bridges and ip_forward are undone).
#
#   bash scripts/compose-test.sh          (root, Debian 12; after `cmake --build build` and `npm run build` in web/)
#
# Prints "compose-test: SKIP ..." and exits 0 when no private dockerd can run here. The image's root file
# system is cached in /var/cache/socnav (docker/base-image.sh): the first run on a machine makes it with
# debootstrap, later runs only import it. Environment:
#   BUILD_DIR (build), SOCNAV_COMPOSE_PORT (18080), SOCNAV_IMAGE_CACHE (/var/cache/socnav),
#   SOCNAV_COMPOSE_KEEP=1 also keeps the private dockerd's data in /var/tmp/socnav-compose,
#   SOCNAV_COMPOSE_AFTER="bash bench/compose_scale.sh 4000 18080" runs a command on the cluster before `down`.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}
port=${SOCNAV_COMPOSE_PORT:-18080}
state=/var/tmp/socnav-compose
docker=/usr/bin/docker            # Debian's CLI: another one may sit first on PATH
compose=/usr/bin/docker-compose   # Debian 12 has compose 1.29 only (no v2 plugin)
t0=$(date +%s)
say() { echo "compose-test: [$(($(date +%s) - t0)) s] $*"; }
skip() { echo "compose-test: SKIP: $*"; exit 0; }

[[ $(id -u) == 0 ]] || skip "needs root to run a private dockerd"
for b in /usr/sbin/dockerd "$docker" "$compose" /usr/sbin/debootstrap iptables-save iptables-restore; do
  command -v "$b" >/dev/null || skip "$b missing (apt-get install docker.io docker-compose debootstrap iptables)"
done
for f in "$build/server/socnavd" "$build/worker/socnav-worker" web/dist/index.html; do
  [[ -e $f ]] || { echo "compose-test: $f missing: build first (cmake --build $build; cd web && npm run build)" >&2; exit 1; }
done
[[ $build == build ]] || { echo "compose-test: the image takes build/ (docker/Dockerfile); BUILD_DIR=$build is not supported" >&2; exit 1; }

# --- the private dockerd, and what it changes on the host ---------------------------------------------------
mkdir -p "$state"
iptables_before=$(iptables-save)
rules_before=$(iptables -S; iptables -t nat -S)
forward_before=$(sysctl -n net.ipv4.ip_forward)
links_before=$(ip -o link show | awk -F': ' '{print $2}' | cut -d@ -f1 | sort)
sock=$state/docker.sock
export DOCKER_HOST=unix://$sock
export COMPOSE_PROJECT_NAME=socnavtest SOCNAV_PORT=$port
export PATH=/usr/bin:$PATH  # compose builds through `docker`: Debian's, not another one first on PATH

dockerd_pid=""
cleanup() {
  local rc=$?
  set +e
  if [[ -n $dockerd_pid ]]; then
    if ((rc != 0)); then
      echo "compose-test: failed; service logs (last lines):"
      "$compose" logs --no-color --tail=30 2>&1 | tail -n 120
    fi
    "$compose" down -v --remove-orphans -t 5 >/dev/null 2>&1
    kill "$dockerd_pid" 2>/dev/null
    for _ in $(seq 100); do kill -0 "$dockerd_pid" 2>/dev/null || break; sleep 0.2; done
    kill -9 "$dockerd_pid" 2>/dev/null
  fi
  # Mounts dockerd left under its folders (overlay layers, network namespaces).
  grep -o " $state/[^ ]*" /proc/mounts | sort -r | xargs -r -n1 umount -l 2>/dev/null
  # iptables: the rules as they were, and no table or chain dockerd added.
  local now
  now=$(iptables-save)
  for t in $(grep -o '^\*[a-z]*' <<<"$now" | tr -d '*'); do
    grep -q "^\*$t\$" <<<"$iptables_before" && continue
    # A table that was not there (iptables-save printed nothing for it): empty, with every built-in chain
    # accepting, as the kernel behaves without it.
    iptables -t "$t" -F
    iptables -t "$t" -X
    for c in $(iptables-save -t "$t" | awk -F'[: ]' '/^:/ && $3 != "-" {print $2}'); do iptables -t "$t" -P "$c" ACCEPT; done
  done
  iptables-restore <<<"$iptables_before"
  sysctl -qw net.ipv4.ip_forward="$forward_before"
  for l in $(ip -o link show | awk -F': ' '{print $2}' | cut -d@ -f1 | sort | comm -13 <(echo "$links_before") -); do
    case $l in docker0|br-*|veth*) ip link delete "$l" 2>/dev/null ;; esac
  done
  if [[ ${SOCNAV_COMPOSE_KEEP:-0} != 1 ]]; then rm -rf "$state"; else rm -rf "$state/exec" "$sock"; fi
  if [[ $(iptables -S; iptables -t nat -S) != "$rules_before" ]]; then
    echo "compose-test: WARNING: iptables differ from before:"
    diff <(echo "$rules_before") <(iptables -S; iptables -t nat -S)
  fi
  say "host restored (iptables rules and policies, ip_forward=$forward_before, no docker0/br-*/veth left)"
  exit $rc
}
trap cleanup EXIT

/usr/sbin/dockerd --data-root "$state/data" --exec-root "$state/exec" --pidfile "$state/dockerd.pid" \
  -H "$DOCKER_HOST" --storage-driver overlay2 >"$state/dockerd.log" 2>&1 &
dockerd_pid=$!
for _ in $(seq 150); do "$docker" info >/dev/null 2>&1 && break; sleep 0.2; done
"$docker" info >/dev/null 2>&1 || { tail -n 20 "$state/dockerd.log"; skip "the private dockerd did not start (log above)"; }
say "private dockerd up ($("$docker" version --format '{{.Server.Version}}'))"

# --- build and up -------------------------------------------------------------------------------------------
bash docker/base-image.sh "$docker" "$build"
say "base image ready"
"$compose" build -q
say "image built ($("$docker" image inspect socnav/cluster:local --format '{{.Size}}' | awk '{printf "%.0f MB", $1/1e6}'))"
"$compose" up -d
url=http://127.0.0.1:$port
for _ in $(seq 120); do
  [[ $(curl -s -o /dev/null -w '%{http_code}' "$url/healthz") == 200 ]] && break
  sleep 0.5
done
curl -sf "$url/healthz" >/dev/null || { curl -s "$url/healthz"; echo; echo "compose-test: socnavd not healthy" >&2; exit 1; }
say "cluster up: $(curl -s "$url/healthz")"
"$compose" exec -T slurmctld sinfo

# --- the demo through the published port --------------------------------------------------------------------
json() { python3 -c "import json,sys; d=json.load(sys.stdin); print(eval(sys.argv[1]))" "$1"; }
exp=$(curl -sf -X POST "$url/v1/experiments" -H 'Content-Type: application/json' -H 'Idempotency-Key: compose-demo' -d @configs/demo.json | json 'd["id"]')
train=$(curl -sf "$url/v1/experiments/$exp" | json 'd["jobs"][0]["id"]')
say "submitted $exp (training $train)"
# Wait for the training to run on a node with a checkpoint stored, then stop that node.
node=""
for _ in $(seq 600); do
  node=$(curl -sf "$url/v1/jobs/$train" | json '(d["slurm"][-1]["node"] if d.get("slurm") and d["slurm"][-1]["state"] == "RUNNING" and any(a["name"] == "checkpoint" for a in d["artifacts"]) else "")')
  [[ -n $node ]] && break
  sleep 1
done
[[ -n $node ]] || { echo "compose-test: the training never ran with a checkpoint" >&2; curl -s "$url/v1/jobs/$train"; exit 1; }
progress=$(curl -sf "$url/v1/jobs/$train" | json 'round(d["progress"], 3)')
say "training runs on $node (progress $progress, checkpoint stored): stopping $node"
"$compose" kill "$node" >/dev/null
for _ in $(seq 900); do
  status=$(curl -sf "$url/v1/experiments/$exp" | json 'd["status"]')
  [[ $status == succeeded || $status == failed || $status == cancelled ]] && break
  sleep 1
done
say "experiment $exp: $status"
curl -sf "$url/v1/experiments/$exp" | python3 -c '
import json, sys, urllib.request
url = sys.argv[1]
e = json.load(sys.stdin)
for brief in e["jobs"]:
    j = json.load(urllib.request.urlopen(url + "/v1/jobs/" + brief["id"]))
    runs = ", ".join("attempt %d: Slurm job %s %s on %s" % (s["attempt"], s["job_id"], s["state"], s["node"] or "-")
                     for s in j.get("slurm", []))
    print("compose-test:   %s %-5s %-9s %s" % (j["id"], j["kind"], j["state"], runs))
' "$url"
[[ $status == succeeded ]] || { echo "compose-test: the demo did not succeed" >&2; exit 1; }
# Every job ran as Slurm jobs on the compute nodes; the training moved from the stopped node to the other.
curl -sf "$url/v1/experiments/$exp" | python3 -c '
import json, sys, urllib.request
url, stopped = sys.argv[1], sys.argv[2]
e = json.load(sys.stdin)
for brief in e["jobs"]:
    j = json.load(urllib.request.urlopen(url + "/v1/jobs/" + brief["id"]))
    s = j.get("slurm", [])
    assert s and all(x["node"] in ("node1", "node2") for x in s if x["node"]), (j["id"], s)
    assert s[-1]["node"] in ("node1", "node2"), (j["id"], s)
t = json.load(urllib.request.urlopen(url + "/v1/jobs/" + e["jobs"][0]["id"]))
s = t["slurm"]
assert s[0]["node"] == stopped and s[-1]["node"] != stopped and len(s) >= 2, s
print("compose-test: training: attempt 1 on %s, finished as attempt %d on %s" % (s[0]["node"], s[-1]["attempt"], s[-1]["node"]))
' "$url" "$node"
curl -sf "$url/v1/jobs/$train/log" | grep -E 'resuming|restored' | head -n 3 | sed 's/^/compose-test:   log: /' || true
echo "compose-test: Slurm's job-completion log (node, start, end of every attempt):"
"$compose" exec -T slurmctld cat /var/log/slurm/jobcomp.txt |
  sed -E 's/.*JobId=([0-9]+) .*Name=([^ ]+) JobState=([A-Z_]+) .*StartTime=([^ ]+) EndTime=([^ ]+) NodeList=([^ ]+).*/compose-test:   Slurm job \1 \2 \3 on \6, \4 -> \5/'
say "PASS"
# SOCNAV_COMPOSE_AFTER: a command to run on the cluster before it comes down (e.g. bench/compose_scale.sh).
if [[ -n ${SOCNAV_COMPOSE_AFTER:-} ]]; then
  say "running: $SOCNAV_COMPOSE_AFTER"
  bash -c "$SOCNAV_COMPOSE_AFTER"
  say "done: $SOCNAV_COMPOSE_AFTER"
fi
