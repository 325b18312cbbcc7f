"""`softarm bench --quick` end to end (real processes: the latency section runs the graph)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration

ROW_KEYS = ('mean_pct', 'median_pct', 'p95_pct', 'mean_mm', 'median_mm', 'p95_mm')


def _numbers(obj, path=''):
    """Every (path, number) in a JSON tree."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _numbers(v, f'{path}/{k}')
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _numbers(v, f'{path}[{i}]')
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        yield path, obj


@pytest.mark.heavy(85)
def test_quick_writes_report_json_and_plots(tmp_path: Path) -> None:
    out = tmp_path / 'bench'
    proc = subprocess.run([sys.executable, '-m', 'softarm_control.cli.main', 'bench', '--quick',
                           '--out', str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert '[bench' in proc.stderr                      # progress on stderr
    for name in ('results.json', 'report.md', 'learning_curves.png', 'throughput.png',
                 'scaling.png'):
        assert (out / name).stat().st_size > 0, name
    assert not (out.parent / 'latest.md').exists()      # only the default location updates it

    res = json.loads((out / 'results.json').read_text())
    assert res['sections_done'] == res['sections_planned']
    for key in ('machine', 'sizes', 'accuracy', 'learning_curves', 'compute', 'scaling',
                'wall_s'):
        assert key in res, key
    assert {'cpu', 'cores', 'versions'} <= set(res['machine'])
    for arm in ('planar', 'limb3d', 'softarm'):
        for vision in ('projected', 'rendered'):
            rows = res['accuracy'][f'{arm}/{vision}']['rows']
            assert {'basic', 'llm'} <= set(rows)
            assert any(k.startswith('cerebellar/') for k in rows)
            for name, row in rows.items():
                for key in ROW_KEYS:
                    assert isinstance(row[key], float), (arm, vision, name, key)
            curve = res['learning_curves'][f'{arm}/{vision}']
            assert len(curve['steps']) == len(curve['basic_mean_pct']) >= 2
            k = res['sizes'][vision]['curve_corrections']
            corrections = res['accuracy'][f'{arm}/{vision}']['correction_curve']
            assert corrections['k'] == list(range(k + 1)) == list(range(len(corrections['mean_pct'])))
    # A regression band on the quick planar run (fixed seeds, so it moves only with the code:
    # basic 3.19 %, llm+3 0.476 % with 2000 steps at the commit that set this band; an
    # untrained map is 35-40 %): room for platform differences, tight enough to catch a
    # learner that learns less or corrections that correct less.
    planar = res['accuracy']['planar/projected']['rows']
    assert planar['basic']['mean_pct'] <= 4.0, planar['basic']
    assert planar['llm+3']['mean_pct'] <= 0.6, planar['llm+3']
    assert planar['llm+3']['mean_pct'] < planar['llm']['mean_pct'] < planar['basic']['mean_pct']
    compute = res['compute']
    for key in ('throughput', 'winner', 'input_dim', 'detector', 'cameras', 'latency'):
        assert compute[key], key
    assert {'ours_updates_per_s', 'minisom_updates_per_s', 'speedup',
            'ours_untruncated_updates_per_s', 'speedup_untruncated', 'susi_updates_per_s',
            'speedup_susi', 'speedup_susi_untruncated', 'qe_susi'} <= set(compute['throughput'][0])
    for section in ('latency', 'graph'):               # a section that could not run fails
        assert compute[section]['available'] is True, (section, compute[section].get('reason'))
    graph = compute['graph']                            # the full graph babbling
    assert graph['steps'] >= res['sizes']['graph_steps'] and graph['steps_per_s'] > 0
    assert graph['inprocess']['steps_per_s'] > 0 and graph['ratio'] > 0
    assert {'step', 'physics', 'render', 'detection', 'map update',
            'transport and the rest'} == set(graph['per_step_ms'])
    nodes = {'softarm_sim', 'target_detector', 'sofm_controller', 'cerebellar_corrector'}
    assert set(graph['cpu_pct_babbling']) == set(graph['cpu_pct_idle']) == nodes
    assert all(isinstance(s['exponent'], float) for s in res['scaling'])
    for path, value in _numbers(res):
        assert math.isfinite(value), path

    report = (out / 'report.md').read_text()
    assert '| arm | vision | method |' in report and 'Machine:' in report
    assert '### Babbling through the node graph against in-process' in report
    assert '## Visually guided corrections' in report and '| K=0 |' in report
    assert '### Map training throughput, ours vs SuSi' in report
