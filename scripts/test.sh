#!/usr/bin/env bash
# Sets up (Debian packages, npm packages), builds, and runs every test of socnav: the C++ unit and integration
# tests (ctest: real daemon, real workers, real SQLite, on loopback ports) and the dashboard's end-to-end tests
# in headless Chromium against a real daemon.
#   bash scripts/test.sh            (as root on Debian 12; BUILD_DIR defaults to build)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${BUILD_DIR:-build}

bash scripts/setup.sh
(cd tests/openapi && npm ci --no-audit --no-fund --loglevel=error)

cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" -j2

# The dashboard is built before ctest: the daemon's tests serve it.
(cd web && npm ci --no-audit --no-fund --loglevel=error && npm run build)

ctest --test-dir "$build" --output-on-failure --timeout 900
SOCNAVD="$PWD/$build/server/socnavd" bash web/tests/run-e2e.sh

# The compose cluster end to end (docker-compose.yml on a private dockerd; scripts/compose-test.sh skips by
# itself where no dockerd can run). Opt-in: on 2 cores a cold run (debootstrap, a 1.1 GB image from the
# Debian archive, the demo experiment with a node stopped mid-training) takes ~15-20 minutes, more than
# the rest of this script together.
if [[ ${SOCNAV_COMPOSE_TEST:-0} == 1 ]]; then
  BUILD_DIR="$build" bash scripts/compose-test.sh
else
  echo "compose-test: skipped (SOCNAV_COMPOSE_TEST=1 bash scripts/test.sh runs it; ~15-20 min cold on 2 cores)"
fi
