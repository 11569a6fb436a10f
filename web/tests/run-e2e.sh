#!/usr/bin/env bash
# End-to-end tests of the dashboard in headless Chromium (node's test runner prints the result lines).
#   web/tests/run-e2e.sh
# Needs: Node >= 20.19 with npm, /usr/bin/chromium (Debian package "chromium"; CHROMIUM overrides), and for
# the real-daemon suite build/server/socnavd and build/worker/socnav-worker (SOCNAVD overrides the daemon;
# without it that suite is skipped with a message, the mock suite still runs).
# SOCNAV_E2E_SPEC, SOCNAV_E2E_TIMEOUT_S, SOCNAV_E2E_MAX_PARALLEL tune the real-daemon run.
set -euo pipefail
cd "$(dirname "$0")/.."

if [[ ! -x "${CHROMIUM:-/usr/bin/chromium}" ]]; then
  echo "run-e2e: no Chromium at ${CHROMIUM:-/usr/bin/chromium} (apt-get install chromium)" >&2
  exit 1
fi
# Install exactly the lockfile's packages unless they are already there, then build web/dist.
if [[ ! -d node_modules/playwright-core || package-lock.json -nt node_modules/.package-lock.json ]]; then
  npm ci --no-audit --no-fund
fi
npm run check
npm run build

rm -rf tests/artifacts
mkdir -p tests/artifacts
exec node --test --test-concurrency=1 tests/
