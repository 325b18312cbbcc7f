#!/usr/bin/env bash
# Set up (idempotent), then run the whole test suite. Extra arguments go to pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
source "$ROOT/scripts/env.sh"
cd "$ROOT"
# Lint first (ruff.toml): a style error fails the suite like a failing test.
ruff check --quiet . || { echo "lint failed: ruff check . (see above)"; exit 1; }
# Two pytest-xdist workers by default (every test has its own ROS domain,
# test/helpers/ros_graph.py): most graph tests wait on real time, so two of them share two
# cores well (a fresh clone: well under the time one after the other).
# SOFTARM_TEST_WORKERS=0 runs them one after the other; later arguments win over these.
exec python -m pytest -n "${SOFTARM_TEST_WORKERS:-2}" --dist worksteal "$@"
