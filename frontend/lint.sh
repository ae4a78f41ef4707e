#!/usr/bin/env bash
# Lint the dashboard: eslint (frontend/eslint.config.js) over its ES modules and their node unit
# tests, then TypeScript over the modules' JSDoc (frontend/tsconfig.json, no output).
# Run by `make lint` after the Python checks; needs the npm devDependencies (frontend/build.sh).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
bin="$root/frontend/node_modules/.bin"
cd "$root"
"$bin/eslint" --max-warnings=0 -c frontend/eslint.config.js frontend/js tests/frontend/js frontend/eslint.config.js
"$bin/tsc" -p frontend/tsconfig.json
