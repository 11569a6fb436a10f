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
