#!/usr/bin/env bash
# The benchmark report in one command (set-up included):
#
#   scripts/bench.sh [--quick] [--out DIR] [--arms ...] [--skip accuracy|compute|latency ...]
#                    [--seeds 10 11 12]
#
# --seeds: one run per seed in <out>/seed-<SEED>/, the figures over them (mean and sample
# standard deviation) in <out>; 10, 11 and 12 are the held-out seeds no tuning touches.
# --quick: small sizes, a smoke run (each run's wall time is in its results.json). Writes
# bench/results/<UTC date>/{results.json,report.md,*.png} and bench/results/latest.md
# (see `softarm bench --help`). Progress on stderr, the report's tables on stdout.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$ROOT/scripts/setup.sh" >&2
# shellcheck disable=SC1091
source "$ROOT/scripts/env.sh"
cd "$ROOT"
exec softarm bench "$@"
