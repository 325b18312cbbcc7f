"""The tables of ../README.md from the JSON files here:
python bench/results/secant-2026-12-21/reported/table.py"""
import json
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent
KEYS = ('mean_error_pct', 'median_error_pct', 'p95_error_pct', 'max_error_pct')
print('| arm | secant | seed | mean % | median % | p95 % | max % | scored | unseen |')
print('|---|---|---|---|---|---|---|---|---|')
summary = []
for arm in ('planar', 'limb3d', 'softarm'):
    for suffix, label in (('', 'config'), ('-no-secant', 'off')):
        means = []
        for seed in (10, 11, 12):
            path = HERE / f'{arm}-s{seed}{suffix}.json'
            if not path.exists():
                continue
            r = json.loads(path.read_text())
            means.append(r['mean_error_pct'])
            cells = ' | '.join(f'{r[k]:.3f}' for k in KEYS)
            secant = 'yes' if r['secant'] else 'no'
            print(f"| {arm} | {secant} | {seed} | {cells} | {r['scored_targets']} | "
                  f"{r['unseen_targets']} |")
        if means:
            sd = f' ± {np.std(means, ddof=1):.3f}' if len(means) > 1 else ''
            summary.append(f'- {arm}, secant {label}: mean {np.mean(means):.3f}{sd} % over '
                           f'{len(means)} seed(s)')
print()
print('\n'.join(summary))
