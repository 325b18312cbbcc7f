#!/usr/bin/env bash
# Set up (idempotent), then run the whole test suite. Extra arguments go to pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
source "$ROOT/scripts/env.sh"
cd "$ROOT"
# Lint first (ruff.toml): a style error fails the suite like a failing test.
ruff check --quiet . || { echo "lint failed: ruff check . (see above)"; exit 1; }
exec python -m pytest "$@"
