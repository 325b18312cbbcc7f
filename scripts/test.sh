#!/usr/bin/env bash
# Set up (idempotent), then run the whole test suite. Extra arguments go to pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
source "$ROOT/scripts/env.sh"
cd "$ROOT"
# Lint first (ruff.toml): a style error fails the suite like a failing test.
ruff check --quiet . || { echo "lint failed: ruff check . (see above)"; exit 1; }
# Three pytest-xdist workers by default (every test has its own ROS domain,
# test/helpers/ros_graph.py), on a 2-core machine too: about a third of the suite's test time
# is waiting (real time, discovery, timeouts), which the third worker fills. Fresh clones of
# 89417a5 here: 342 s with two workers, 280 and 281 s with three, for 450 and 470 CPU-s.
# SOFTARM_TEST_WORKERS=0 runs them one after the other; later arguments win over these.
exec python -m pytest -n "${SOFTARM_TEST_WORKERS:-3}" --dist worksteal "$@"
