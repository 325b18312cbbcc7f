#!/usr/bin/env bash
# The corrected reach with and without the secant update, in-process with rendered cameras,
# on the tuning seeds 2 and 3 (never the reported 10-12): one JSON per arm, seed and setting.
#   bash bench/results/secant-2026-12-21/run.sh [ARM ...]
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
source "$HERE/../../../scripts/env.sh"
declare -A STEPS=([planar]=1000 [limb3d]=1000 [softarm]=1500)
ARMS=("$@")
[ ${#ARMS[@]} -gt 0 ] || ARMS=(planar limb3d softarm)
for arm in "${ARMS[@]}"; do
  for seed in 2 3; do
    for setting in no-secant secant; do
      softarm experiment --arm "$arm" --steps "${STEPS[$arm]}" --targets 30 --seed "$seed" \
        --map llm --corrections 5 --vision rendered --"$setting" --quiet \
        --json "$HERE/$arm-s$seed-$setting.json" > /dev/null
      echo "$arm seed $seed $setting: done"
    done
  done
done
