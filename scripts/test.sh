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

# The compose cluster end to end (docker-compose.yml on a private dockerd: build, up, the demo through the
# published port with a compute node stopped mid-training, down; the host is left as it was).
# scripts/compose-test.sh skips by itself, saying why, where no dockerd can run. SOCNAV_COMPOSE_TEST=0 skips it.
if [[ ${SOCNAV_COMPOSE_TEST:-1} != 0 ]]; then
  BUILD_DIR="$build" bash scripts/compose-test.sh
else
  echo "compose-test: skipped (SOCNAV_COMPOSE_TEST=0)"
fi
