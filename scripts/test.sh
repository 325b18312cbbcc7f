#!/usr/bin/env bash
# Set up (idempotent), then run the whole test suite. Extra arguments go to pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
source "$ROOT/scripts/env.sh"
cd "$ROOT"
# Lint first (ruff.toml): a style error fails the suite like a failing test.
ruff check --quiet . || { echo "lint failed: ruff check . (see above)"; exit 1; }
# One after the other by default: on two cores, parallel workers load the machine enough to
# delay real-time graph tests. SOFTARM_TEST_WORKERS=3 runs three pytest-xdist workers (every
# test has its own ROS domain, test/helpers/ros_graph.py); later arguments win over these.
exec python -m pytest -n "${SOFTARM_TEST_WORKERS:-0}" --dist worksteal "$@"
