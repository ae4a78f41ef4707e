#!/usr/bin/env bash
# Vendor the dashboard's only third-party asset (uPlot) from the lockfile: no CDN, works offline.
# Idempotent; run by `make serve` and `make test` (or by hand: frontend/build.sh).
set -euo pipefail
cd "$(dirname "$0")"
if [[ ! -f node_modules/uplot/package.json || package-lock.json -nt node_modules/.package-lock.json ]]; then
  npm ci --no-audit --no-fund --loglevel=error
fi
mkdir -p vendor
cp node_modules/uplot/dist/uPlot.iife.min.js node_modules/uplot/dist/uPlot.min.css vendor/
