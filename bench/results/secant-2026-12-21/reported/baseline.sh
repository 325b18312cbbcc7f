#!/usr/bin/env bash
# As run.sh, with the secant update off (--no-secant): the same reaches with the map's A_c.
#   bash bench/results/secant-2026-12-21/reported/baseline.sh [ARM ...]
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/../../../../scripts/env.sh"
ARMS=("$@")
[ ${#ARMS[@]} -gt 0 ] || ARMS=(planar limb3d)
for arm in "${ARMS[@]}"; do
  for seed in 10 11 12; do
    softarm experiment --arm "$arm" --steps 3000 --targets 100 --seed "$seed" --map llm \
      --corrections 5 --vision rendered --no-secant --quiet \
      --json "$HERE/$arm-s$seed-no-secant.json" > /dev/null
    echo "$arm seed $seed no-secant: done"
  done
done
