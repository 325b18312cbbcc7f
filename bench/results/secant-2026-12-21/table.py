"""The table of README.md from the JSON files beside it: python bench/results/secant-2026-12-21/table.py"""
import json
from pathlib import Path

HERE = Path(__file__).parent
KEYS = ('mean_error_pct', 'median_error_pct', 'p95_error_pct', 'max_error_pct')
print('| arm | seed | secant | mean % | median % | p95 % | max % | targets scored |')
print('|---|---|---|---|---|---|---|---|')
for arm in ('planar', 'limb3d', 'softarm'):
    for seed in (2, 3):
        for setting in ('no-secant', 'secant'):
            path = HERE / f'{arm}-s{seed}-{setting}.json'
            if not path.exists():
                continue
            r = json.loads(path.read_text())
            cells = ' | '.join(f'{r[k]:.3f}' for k in KEYS)
            print(f"| {arm} | {seed} | {'yes' if r['secant'] else 'no'} | {cells} | "
                  f"{r['scored_targets']} |")
