"""The experiment's pure logic: phases, settling in message time, workspace, results files."""

import json

import numpy as np
import pytest

from softarm_control.config import ConfigError, from_params
from softarm_control.supervisor import (ExperimentConfig, ExperimentResults, Phase, PhaseClock,
                                        PhaseError, SettleDetector, TargetResult,
                                        WorkspaceTracker, distance_m)


def test_phases_go_forward_and_may_skip_only_optional_ones():
    clock = PhaseClock(wall_s=0.0, sim_ns=0)
    clock.enter(Phase.BABBLE, 1.0, 1_000_000_000)           # untrained skipped: optional
    clock.enter(Phase.BASIC, 11.0, 101_000_000_000)
    with pytest.raises(PhaseError, match="'basic' to 'babble'"):
        clock.enter(Phase.BABBLE, 12.0, 0)
    clock.enter(Phase.DONE, 15.0, 131_000_000_000)          # practice skipped: optional
    assert clock.wall_s == {'babble': 10.0, 'basic': 4.0}
    assert clock.sim_s == {'babble': 100.0, 'basic': 30.0}


def test_babble_cannot_be_skipped():
    clock = PhaseClock(0.0, 0)
    with pytest.raises(PhaseError):
        clock.enter(Phase.BASIC, 1.0, 0)


def test_settle_needs_slow_joints_for_the_hold_time_in_message_time():
    det = SettleDetector(velocity=0.02, hold_ns=200_000_000)
    det.arm(since_ns=1_000_000_000)
    slow, fast = np.array([0.001, -0.01]), np.array([0.0, 0.5])
    assert not det.update(500_000_000, slow)                 # before the command: ignored
    assert not det.update(1_000_000_000, slow)
    assert not det.update(1_100_000_000, slow)
    assert not det.update(1_150_000_000, fast)                # moving again: restart the hold
    assert not det.update(1_200_000_000, slow)
    assert not det.update(1_350_000_000, slow)
    assert det.update(1_400_000_000, slow)
    # Independent of wall time: the same stamps fed instantly give the same answer.
    det.arm(since_ns=2_000_000_000)
    assert not det.update(2_100_000_000, slow)
    assert det.update(2_300_000_000, slow)


def test_workspace_extent_is_the_largest_side_of_the_box():
    ws = WorkspaceTracker()
    with pytest.raises(ValueError):
        _ = ws.extent_m
    for p in ([0, 0, 0], [0.3, 0.1, 0], [0.1, -0.2, 0.05], [np.nan, 0, 0]):
        ws.add(np.array(p, dtype=float))
    assert len(ws) == 3                                        # the NaN sample is dropped
    assert ws.extent_m == pytest.approx(0.3)


def test_config_validation_names_the_key():
    with pytest.raises(ConfigError, match='run_dir'):
        from_params(ExperimentConfig, {})
    with pytest.raises(ConfigError, match='steps'):
        from_params(ExperimentConfig, {'run_dir': '/tmp/x', 'steps': 0})
    with pytest.raises(ConfigError, match='arm'):
        from_params(ExperimentConfig, {'run_dir': '/tmp/x', 'arm': 'octopus'})
    with pytest.raises(ConfigError, match='unknown'):
        from_params(ExperimentConfig, {'run_dir': '/tmp/x', 'stepz': 10})


def _results() -> ExperimentResults:
    targets = [
        TargetResult(0, [0.1, 0.2, 0.0], untrained_m=0.2, basic_m=0.02, cerebellar_m=0.002,
                     practice_iterations=12, practice_success=True,
                     curve_m=[(1, 0.015), (2, 0.008), (12, 0.002)]),
        TargetResult(1, [0.3, 0.0, 0.0], untrained_m=0.4, basic_m=0.04, cerebellar_m=0.01,
                     practice_iterations=100, practice_success=False),
    ]
    return ExperimentResults('planar', 300, 1, 'graph', workspace_extent_m=1.0, targets=targets,
                             phase_wall_s={'babble': 30.0, 'basic': 5.0})


def test_summary_in_percent_of_the_extent():
    s = _results().summary()
    assert s['untrained']['mean_error_pct'] == pytest.approx(30.0)
    assert s['basic']['mean_error_pct'] == pytest.approx(3.0)
    assert s['cerebellar']['median_error_pct'] == pytest.approx(0.6)
    assert s['practice']['median_iterations'] == pytest.approx(56.0)
    assert s['practice']['success_rate'] == pytest.approx(0.5)
    assert s['wall_s'] == pytest.approx(35.0)


def test_a_stage_that_did_not_run_is_absent_not_zero():
    r = _results()
    for t in r.targets:
        t.cerebellar_m = None
        t.practice_iterations = None
        t.practice_success = None
    s = r.summary()
    assert 'cerebellar' not in s and 'practice' not in s
    assert '| 0 | 20.00 | 2.00 | - | - | - |' in r.markdown()


def test_write_json_and_markdown(tmp_path):
    paths = _results().write(tmp_path / 'run')
    data = json.loads(paths['json'].read_text())
    assert data['summary']['basic']['mean_error_pct'] == pytest.approx(3.0)
    assert data['targets'][1]['cerebellar_error_pct'] == pytest.approx(1.0)
    md = paths['markdown'].read_text()
    assert md.startswith('# Reach error, planar (graph)')
    assert '| mean | 30.00 | 3.00 | 0.60 | median 56 | 50% |' in md
    assert not list((tmp_path / 'run').glob('.*tmp'))          # no temp files left
    table = _results().text_table()
    assert 'cerebellar %' in table.splitlines()[0]


def test_distance():
    assert distance_m(np.array([0.0, 3.0, 4.0]), np.zeros(3)) == pytest.approx(5.0)
