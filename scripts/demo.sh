#!/usr/bin/env bash
# The main job: set up (Debian packages; skipped with SOCNAV_SKIP_SETUP=1), build, start socnavd on ./data
# (unless one already answers), submit the demo experiment, and print where to follow it.
# Usage: scripts/demo.sh [SPEC.json]   (env: SOCNAV_PORT, SOCNAV_TOKEN, BUILD_DIR, SOCNAV_SKIP_SETUP)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
port=${SOCNAV_PORT:-8080}
url="http://127.0.0.1:$port"
build=${BUILD_DIR:-build}
spec=${1:-configs/demo.json}
[[ ${SOCNAV_SKIP_SETUP:-0} == 1 ]] || bash scripts/setup.sh
auth=()
[[ -n ${SOCNAV_TOKEN:-} ]] && auth=(-H "Authorization: Bearer $SOCNAV_TOKEN")

if ! curl -fsS "$url/healthz" >/dev/null 2>&1; then
  if [[ ! -x $build/server/socnavd || ! -x $build/worker/socnav-worker ]]; then
    echo "demo: building socnavd and socnav-worker in $build (first time: several minutes)"
    cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release >/dev/null
    cmake --build "$build" --target socnavd socnav-worker -j2
  fi
  if [[ ! -f web/dist/index.html ]]; then
    echo "demo: building the dashboard (web/dist)"
    (cd web && npm ci --no-audit --no-fund --loglevel=error && npm run build) >/dev/null
  fi
  mkdir -p data
  nohup "$build/server/socnavd" --listen "127.0.0.1:$port" --data data --quiet >>data/socnavd.log 2>&1 &
  echo $! >data/socnavd.pid
  echo "demo: started socnavd (pid $!, log data/socnavd.log)"
  for _ in $(seq 1 100); do
    curl -fsS "$url/healthz" >/dev/null 2>&1 && break
    sleep 0.2
  done
  curl -fsS "$url/healthz" >/dev/null || { echo "demo: socnavd did not come up; see data/socnavd.log"; exit 1; }
else
  echo "demo: socnavd already answers at $url"
fi

reply=$(curl -sS -X POST "$url/v1/experiments" "${auth[@]}" -H "Content-Type: application/json" \
  -H "Idempotency-Key: demo-$(sha256sum "$spec" | cut -c1-16)" --data-binary @"$spec")
id=$(printf '%s' "$reply" | sed -n 's/.*"id":"\(exp-[0-9]*\)".*/\1/p' | head -n1)
if [[ -z $id ]]; then
  echo "demo: submit failed: $reply"
  exit 1
fi
cat <<EOT
demo: submitted $spec as $id

  dashboard:  $url/#/experiments/$id
  status:     curl -s $url/v1/experiments/$id
  results:    curl -s $url/v1/experiments/$id/results
  as CSV:     curl -s -H 'Accept: text/csv' $url/v1/experiments/$id/results
  curves:     curl -s '$url/v1/experiments/$id/curves?points=200'
  cancel:     curl -s -X POST $url/v1/experiments/$id/cancel
  stop:       kill \$(cat data/socnavd.pid)
EOT
