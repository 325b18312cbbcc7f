#!/usr/bin/env bash
# Set up (idempotent), then run the whole test suite. Extra arguments go to pytest.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh"
source "$ROOT/scripts/env.sh"
cd "$ROOT"
# Lint first (ruff.toml): a style error fails the suite like a failing test.
ruff check --quiet . || { echo "lint failed: ruff check . (see above)"; exit 1; }
# Three workers on the two cores: most integration tests wait on processes and DDS, and every
# one runs in its own ROS domain (test/helpers/ros_graph.py), so they overlap safely.
# SOFTARM_TEST_WORKERS=0 runs them one after the other; later arguments win over these.
exec python -m pytest -n "${SOFTARM_TEST_WORKERS:-3}" --dist worksteal "$@"
