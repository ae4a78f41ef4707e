#!/usr/bin/env bash
# Vendor the third-party assets from the lockfile, so nothing loads from a CDN and all works
# offline: uPlot (the dashboard's charts) and Swagger UI (the API docs at /docs); the lockfile's
# devDependencies (eslint, typescript) stay in node_modules for lint.sh.
# Idempotent; run by `make serve`, `make lint` and `make test` (or by hand: frontend/build.sh).
# --ignore-scripts: no package needs one, and swagger-ui-dist's @scarf/scarf would phone home.
set -euo pipefail
cd "$(dirname "$0")"
if [[ ! -f node_modules/uplot/package.json || ! -f node_modules/swagger-ui-dist/package.json ||
  ! -f node_modules/eslint/package.json || ! -f node_modules/typescript/package.json ||
  package-lock.json -nt node_modules/.package-lock.json ]]; then
  npm ci --no-audit --no-fund --ignore-scripts --loglevel=error
fi
mkdir -p vendor
cp node_modules/uplot/dist/uPlot.iife.min.js node_modules/uplot/dist/uPlot.min.css vendor/
swagger=node_modules/swagger-ui-dist
cp "$swagger/swagger-ui-bundle.js" "$swagger/swagger-ui.css" "$swagger/favicon-32x32.png" vendor/
