"""Figures over held-out seeds: one benchmark run per seed, aggregated into mean and spread.

A seed fixes everything random in a run (babbling, targets, pixel noise, practice), so the
spread over seeds is the figure's own variability, the thing a reader needs beside its mean.
`aggregate` takes the results.json of runs that differ only in their seed and gives, per
accuracy entry (`arm/vision`) and row (`basic`, `llm+3`, `cerebellar/<variant>`, ...), each
statistic's mean, sample standard deviation and per-seed values. Only rows every run has are
aggregated; the others are listed as missing, not averaged over fewer seeds.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ['STATS', 'SeedsError', 'aggregate', 'mean_sd', 'row_stats']

#: row statistics aggregated over seeds (those a row has)
STATS = ('mean_pct', 'median_pct', 'p95_pct', 'success_rate', 'observed_success_rate',
         'median_iterations')


class SeedsError(ValueError):
    """The runs cannot be aggregated (different sizes, repeated seeds, nothing in common)."""


def mean_sd(values: list[float]) -> tuple[float, float | None]:
    """(mean, sample standard deviation; None for a single value)."""
    n = len(values)
    mean = sum(values) / n
    if n < 2:
        return mean, None
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))


def aggregate(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """{'seeds': [...], 'rows': {key: {row: {stat: {'mean', 'sd', 'values'}, 'scored': [...]}}},
    'missing': ['key row', ...]} over `runs` (results.json dicts, one per seed)."""
    if len(runs) < 2:
        raise SeedsError('aggregating seeds needs at least two runs')
    seeds = [r.get('seed') for r in runs]
    if len(set(seeds)) != len(seeds):
        raise SeedsError(f'seeds {seeds}: each run must have its own seed')
    modes = {r.get('mode') for r in runs}
    if len(modes) != 1:
        raise SeedsError(f'runs of different sizes ({sorted(map(str, modes))}) cannot be '
                         'aggregated')
    first = runs[0].get('accuracy', {})
    rows: dict[str, dict[str, Any]] = {}
    missing = []
    for key, entry in first.items():
        for name in entry['rows']:
            per_seed = [r.get('accuracy', {}).get(key, {}).get('rows', {}).get(name)
                        for r in runs]
            if any(row is None for row in per_seed):
                missing.append(f'{key} {name}')
                continue
            rows.setdefault(key, {})[name] = row_stats(per_seed)
    if not rows:
        raise SeedsError('the runs have no accuracy row in common')
    return {'seeds': seeds, 'rows': rows, 'missing': missing}


def row_stats(per_seed: list[dict[str, Any]]) -> dict[str, Any]:
    """{'scored': [...], stat: {'mean', 'sd', 'values'}} of one accuracy row over its runs
    (one run: sd None); a statistic missing or not finite in some run is left out."""
    out: dict[str, Any] = {'scored': [row.get('scored') for row in per_seed]}
    for stat in STATS:
        values = [row.get(stat) for row in per_seed]
        if any(v is None or not math.isfinite(float(v)) for v in values):
            continue
        values = [float(v) for v in values]
        mean, sd = mean_sd(values)
        out[stat] = {'mean': mean, 'sd': sd, 'values': values}
    return out
