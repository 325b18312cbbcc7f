#!/usr/bin/env bash
# Issue 15's protocol for the corrected reach: the reported seeds 10, 11 and 12, 3000
# babbling steps, 100 targets, rendered cameras, in-process through the classes the graph
# runs, K = 5, each arm's config (correction_secant as config/<arm>.yaml sets it).
#   bash bench/results/secant-2026-12-21/reported/run.sh [ARM ...]
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/../../../../scripts/env.sh"
ARMS=("$@")
[ ${#ARMS[@]} -gt 0 ] || ARMS=(planar limb3d softarm)
for arm in "${ARMS[@]}"; do
  for seed in 10 11 12; do
    softarm experiment --arm "$arm" --steps 3000 --targets 100 --seed "$seed" --map llm \
      --corrections 5 --vision rendered --quiet --json "$HERE/$arm-s$seed.json" > /dev/null
    echo "$arm seed $seed: done"
  done
done
