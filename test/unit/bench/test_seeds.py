"""Figures over held-out seeds: aggregation, the report's table, the README's cells."""

from __future__ import annotations

import argparse
import copy
import json
import math
from pathlib import Path

import pytest

from softarm_control.bench import readme, report, seeds
from softarm_control.cli import bench as cli

ROOT = Path(__file__).resolve().parents[3]
COMMITTED = ROOT / 'bench/results/2026-12-13/results.json'


def _run(seed: int, scale: float) -> dict:
    """The committed results as if run on `seed`, every row's error scaled by `scale`."""
    run = copy.deepcopy(json.loads(COMMITTED.read_text()))
    run['seed'] = seed
    for entry in run['accuracy'].values():
        for row in entry['rows'].values():
            for key in ('mean_pct', 'median_pct', 'p95_pct'):
                row[key] *= scale
    return run


def test_mean_and_sample_spread_per_row():
    runs = [_run(10, 1.0), _run(11, 1.1), _run(12, 1.2)]
    agg = seeds.aggregate(runs)
    assert agg['seeds'] == [10, 11, 12] and agg['missing'] == []
    base = runs[0]['accuracy']['planar/projected']['rows']['basic']['mean_pct']
    stat = agg['rows']['planar/projected']['basic']['mean_pct']
    assert stat['values'] == pytest.approx([base, 1.1 * base, 1.2 * base])
    assert stat['mean'] == pytest.approx(1.1 * base)
    assert stat['sd'] == pytest.approx(0.1 * base)          # sample sd (n - 1)
    assert agg['rows']['planar/projected']['basic']['scored'] == [100, 100, 100]
    # a statistic the row has not (no practice for the basic map) is not made up
    assert 'median_iterations' not in agg['rows']['planar/projected']['basic']
    assert math.isfinite(agg['rows']['planar/projected']['cerebellar/bipolar_best']
                         ['success_rate']['mean'])


def test_a_row_missing_in_one_seed_is_listed_not_averaged_over_fewer():
    runs = [_run(10, 1.0), _run(11, 1.0)]
    del runs[1]['accuracy']['softarm/rendered']['rows']['llm+3']
    agg = seeds.aggregate(runs)
    assert 'llm+3' not in agg['rows']['softarm/rendered']
    assert agg['missing'] == ['softarm/rendered llm+3']


@pytest.mark.parametrize('mutate, match', [
    (lambda rs: rs[:1], 'at least two runs'),
    (lambda rs: [rs[0], rs[0]], 'its own seed'),
    (lambda rs: [rs[0], {**rs[1], 'mode': 'quick'}], 'different sizes'),
    (lambda rs: [rs[0], {**rs[1], 'accuracy': {}}], 'no accuracy row in common'),
])
def test_runs_that_cannot_be_aggregated_say_why(mutate, match):
    with pytest.raises(seeds.SeedsError, match=match):
        seeds.aggregate(mutate([_run(10, 1.0), _run(11, 1.1)]))


def test_readme_cells_are_mean_and_spread_and_name_the_seeds():
    runs = [_run(10, 1.0), _run(11, 1.1), _run(12, 1.2)]
    combined = cli.combine_seeds(runs, ['a/results.json', 'b/results.json', 'c/results.json'])
    block = readme.section(combined, 'bench/results/x/results.json')
    assert 'seeds 10, 11, 12, one run each' in block
    stat = combined['seeds']['rows']['planar/projected']['basic']['mean_pct']
    assert f"{stat['mean']:.3g} ± {stat['sd']:.3g} %" in block
    assert '(100/100/100 targets)' in block
    table = report.seeds_table(combined)
    assert '[seed 11](b/results.json)' in table and '| planar | projected | basic |' in table


def test_from_json_with_several_seeds_writes_the_figures_over_them(tmp_path):
    paths = []
    for seed, scale in ((10, 1.0), (11, 1.1)):
        (tmp_path / f'seed-{seed}').mkdir()
        path = tmp_path / f'seed-{seed}' / 'results.json'
        path.write_text(json.dumps(_run(seed, scale)))
        paths.append(path)
    out = tmp_path / 'all'
    args = argparse.Namespace(from_json=paths, out=out, note=[])
    assert cli.rewrite_from_json(args, tmp_path / 'results-root', cli.Log(False)) == 0
    results = json.loads((out / 'results.json').read_text())
    assert results['seeds']['seeds'] == [10, 11]
    assert [r['results'] for r in results['seeds']['runs']] == \
        ['../seed-10/results.json', '../seed-11/results.json']
    text = (out / 'report.md').read_text()
    assert 'Mean ± sample standard deviation over the seeds 10, 11' in text
    # a file that cannot be read is an error that says so (exit 2), not a traceback
    bad = argparse.Namespace(from_json=[paths[0], paths[1], tmp_path / 'missing.json'], out=out,
                             note=[])
    assert cli.rewrite_from_json(bad, tmp_path / 'results-root', cli.Log(False)) == 2


def test_seeds_option_runs_every_seed_and_the_seed_free_sections_once(tmp_path, monkeypatch):
    calls = []

    def fake_measure(args, seed, skip, out_dir, latest, log):
        calls.append((seed, sorted(skip), out_dir, latest))
        return 0, _run(seed, 1.0 + (seed - 10) / 10)

    monkeypatch.setattr(cli, 'measure', fake_measure)
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    args = parser.parse_args(['--seeds', '10', '11', '12', '--out', str(tmp_path), '--quiet'])
    assert cli.run(args) == 0
    assert [c[0] for c in calls] == [10, 11, 12]
    assert calls[0][1] == [] and calls[1][1] == calls[2][1] == ['compute', 'graph', 'latency']
    assert [c[2] for c in calls] == [tmp_path / f'seed-{s}' for s in (10, 11, 12)]
    assert all(c[3] is None for c in calls)          # latest.md and the README: combined only
    results = json.loads((tmp_path / 'results.json').read_text())
    assert results['seeds']['seeds'] == [10, 11, 12]
    args = parser.parse_args(['--seeds', '10', '10', '--out', str(tmp_path), '--quiet'])
    assert cli.run(args) == 2
    calls.clear()                                     # one seed: a plain run in <out>
    args = parser.parse_args(['--seeds', '11', '--out', str(tmp_path / 'one'), '--quiet'])
    assert cli.run(args) == 0
    assert calls == [(11, [], tmp_path / 'one', None)]
