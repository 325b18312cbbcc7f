"""The experiment's pure logic: phases, settling in message time, workspace, results files."""

import json

import numpy as np
import pytest

from softarm_control.experiment.procedure import (
    BabbleResume,
    ExperimentResults,
    Phase,
    PhaseClock,
    PhaseError,
    PracticeReport,
    ReachOutcome,
    SettleDetector,
    TargetResult,
    WorkspaceTracker,
    distance_m,
    run_experiment,
)
from softarm_control.params.experiment import ExperimentConfig
from softarm_core.config import ConfigError, from_params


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
                             phase_wall_s={'babble': 30.0, 'basic': 5.0}, delta_hat=0.005)


def test_summary_in_percent_of_the_extent():
    s = _results().summary()
    assert s['untrained']['mean_error_pct'] == pytest.approx(30.0)
    assert s['basic']['mean_error_pct'] == pytest.approx(3.0)
    assert s['cerebellar']['median_error_pct'] == pytest.approx(0.6)
    assert s['practice']['median_iterations'] == pytest.approx(56.0)
    assert s['practice']['success_rate'] == pytest.approx(0.5)
    assert s['wall_s'] == pytest.approx(35.0)


def test_practice_success_is_ground_truth_and_observed_psi_is_beside_it():
    r = _results()         # delta-hat 0.5 % of a 1 m extent: 5 mm
    r.targets[0].cerebellar_m = 0.006     # psi = 1 reported, but 6 mm from the target
    r.targets[1].cerebellar_m = 0.004     # psi = 0 reported, yet within 5 mm by ground truth
    r.targets.append(TargetResult(2, [0.0, 0.3, 0.0], basic_m=0.003, cerebellar_m=0.003,
                                  practice_iterations=0, practice_success=True))
    r.targets.append(TargetResult(3, [0.0, 0.0, 0.3]))    # not practised / not scored: failed
    p = r.summary()['practice']
    assert p['success_rate'] == pytest.approx(2 / 4)
    assert p['success_at_0_iterations'] == pytest.approx(1 / 4)
    assert p['observed_success_rate'] == pytest.approx(2 / 4)
    r.targets[1].cerebellar_m = 0.0051
    assert r.summary()['practice']['success_rate'] == pytest.approx(1 / 4)
    back = ExperimentResults.from_dict(json.loads(json.dumps(r.to_dict())))
    assert back.summary()['practice'] == r.summary()['practice']
    r.delta_hat = None      # no threshold known (no report came): no ground-truth figure
    assert r.summary()['practice']['success_rate'] is None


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
    # no corrected stage; target 1 ends 1 cm off with delta-hat 5 mm: failed by ground truth
    assert '| mean | 30.00 | 3.00 | - | 0.60 | median 56 | 50% | 50% |' in md
    assert '| 1 | 40.00 | 4.00 | - | 1.00 | 100 | no | no |' in md
    assert not list((tmp_path / 'run').glob('.*tmp'))          # no temp files left
    table = _results().text_table()
    assert 'cerebellar %' in table.splitlines()[0]


def test_distance():
    assert distance_m(np.array([0.0, 3.0, 4.0]), np.zeros(3)) == pytest.approx(5.0)


class FakePort:
    """An in-process stand-in for the graph: a 'map' whose reach error shrinks with babbling,
    and a corrector that halves the error each practice iteration. Records the call order."""

    def __init__(self):
        self.calls = []
        self.t_ns = 0
        self.trained = 0

    def sim_time_ns(self):
        self.t_ns += 1_000_000_000
        return self.t_ns

    def set_babble(self, on):
        self.calls.append(('babble', on))

    def set_cerebellar(self, on):
        self.calls.append(('cerebellar', on))

    def prime_map(self):
        self.calls.append(('prime',))

    def babble(self, steps, workspace):
        self.calls.append(('babble', True))
        rng = np.random.default_rng(0)
        for _ in range(steps):
            p = rng.uniform(-0.5, 0.5, 2)
            workspace.add(np.append(p, 0.0))
            workspace.add_pixels(100 * p + 200)
        self.trained = steps
        self.calls += [('steps', steps), ('babble', False)]
        return steps

    def save_map(self):
        self.calls.append(('save',))
        return 'saved'

    def set_corrector_extent(self, extent_px, extent_m):
        self.calls.append(('extent', round(extent_px)))
        self.extent_m = extent_m

    def _error(self):
        return 0.2 / (1 + self.trained / 10)

    def reach(self, target):
        self.calls.append(('reach',))
        return ReachOutcome(target + np.array([self._error(), 0, 0]), target)

    def set_corrected(self, on):
        self.calls.append(('corrected', on))

    def reach_corrected(self, target):
        self.calls.append(('reach_corrected',))
        return ReachOutcome(target + np.array([self._error() / 4, 0, 0]), target)

    def practice(self, target):
        self.calls.append(('practice',))
        errs = [self._error() / 2 ** k for k in range(1, 6)]
        return PracticeReport(target + np.array([errs[-1], 0, 0]), target, 5, True,
                              list(enumerate(errs, 1)), delta_hat=0.01)


def test_procedure_runs_the_phases_in_order_and_scores_them():
    cfg = ExperimentConfig(steps=90, targets=2, run_dir='/unused')
    port = FakePort()
    said = []
    wall = iter(range(100))
    res = run_experiment(cfg, port, np.array([[0.1, 0, 0], [0.2, 0, 0]]),
                         lambda: float(next(wall)), said.append)
    assert port.calls == [('cerebellar', False), ('prime',), ('reach',), ('reach',),
                          ('babble', True), ('steps', 90), ('babble', False), ('save',),
                          ('reach',), ('reach',), ('reach_corrected',),
                          ('reach_corrected',), ('corrected', False), ('extent', 99),
                          ('cerebellar', True), ('practice',), ('practice',), ('cerebellar', False)]
    s = res.summary()
    extent = res.workspace_extent_m
    assert 0.8 < extent <= 1.0
    assert s['untrained']['mean_error_pct'] == pytest.approx(100 * 0.2 / extent)
    assert s['basic']['mean_error_pct'] == pytest.approx(100 * 0.02 / extent)
    assert s['corrected']['mean_error_pct'] == pytest.approx(100 * 0.02 / 4 / extent)
    assert s['cerebellar']['mean_error_pct'] == pytest.approx(100 * 0.02 / 32 / extent)
    assert s['practice'] == {'median_iterations': 5.0, 'p90_iterations': 5.0, 'success_rate': 1.0,
                             'success_at_0_iterations': 0.0, 'observed_success_rate': 1.0}
    assert res.delta_hat == 0.01          # from the corrector's reports
    assert list(res.phase_wall_s) == ['untrained', 'babble', 'basic', 'corrected', 'practice']
    assert res.curve_pct(res.targets[0])[0] == (1, pytest.approx(100 * 0.01 / extent))
    assert 'phase babble' in said
    assert 80 < res.workspace_extent_px <= 100
    assert port.extent_m == extent        # stereo's delta-hat reference, in metres


def test_procedure_without_baseline_and_practice():
    cfg = ExperimentConfig(steps=10, targets=1, run_dir='/unused', score_untrained=False,
                           stage='map')
    port = FakePort()
    res = run_experiment(cfg, port, np.zeros((1, 3)), lambda: 0.0, lambda s: None)
    assert ('practice',) not in port.calls and ('prime',) not in port.calls
    assert port.calls.count(('reach',)) == 1
    assert set(res.summary()) >= {'basic'} and 'cerebellar' not in res.summary()


def test_stage_practice_continues_the_results_of_stage_map(tmp_path):
    targets = np.array([[0.1, 0, 0], [0.2, 0, 0]])
    port = FakePort()
    first = run_experiment(ExperimentConfig(steps=30, targets=2, run_dir=str(tmp_path),
                                            stage='map'), port, targets, lambda: 1.0,
                           lambda s: None)
    first.write(tmp_path)
    again = ExperimentResults.read(tmp_path)
    assert again.to_dict() == first.to_dict()
    port.calls.clear()
    cfg = ExperimentConfig(steps=30, targets=2, run_dir=str(tmp_path), stage='practice')
    wall = iter(range(100))
    res = run_experiment(cfg, port, targets, lambda: float(next(wall)), lambda s: None,
                         previous=again)
    assert port.calls == [('extent', round(first.workspace_extent_px)), ('cerebellar', True),
                          ('practice',), ('practice',), ('cerebellar', False)]
    assert port.extent_m == first.workspace_extent_m
    s = res.summary()
    assert s['basic']['mean_error_pct'] == pytest.approx(first.summary()['basic']['mean_error_pct'])
    assert s['cerebellar']['mean_error_pct'] < s['basic']['mean_error_pct']
    assert list(res.phase_wall_s) == ['untrained', 'babble', 'basic', 'corrected', 'practice']
    assert res.phase_wall_s['basic'] == first.phase_wall_s['basic']
    with pytest.raises(ValueError, match='other targets'):
        run_experiment(cfg, port, targets + 1, lambda: 2.0, lambda s: None, previous=again)
    with pytest.raises(ValueError, match='no results'):
        ExperimentResults.read(tmp_path / 'nothing')


# --- resume ------------------------------------------------------------------------------------

class StepPort(FakePort):
    """Babbling whose step i always takes the hand to the same place (as the planar arm
    under the same command does); `crash_after` steps, it dies like an interrupted run."""

    def __init__(self, crash_after=None):
        super().__init__()
        self.crash_after = crash_after

    def babble(self, steps, workspace):
        self.calls.append(('babble', steps))
        for _ in range(steps):
            if self.crash_after is not None and workspace.next_step >= self.crash_after:
                raise RuntimeError('power loss')
            p = np.random.default_rng(workspace.next_step).uniform(-0.5, 0.5, 2)
            workspace.record(np.append(p, 0.0), 100 * p + 200)
        self.trained = workspace.next_step
        return steps


def test_workspace_log_resumes_at_the_autosaved_step(tmp_path):
    log = tmp_path / 'babble_workspace.csv'
    ws = WorkspaceTracker(log)
    for i in range(10):
        ws.record(np.array([i, 0.0, -i]), None if i == 3 else np.array([i, 2.0 * i]))
    with open(log, 'a') as f:
        f.write('10,0.5,0.')                             # the line the crash cut short
    back = WorkspaceTracker.resume(log, steps=6)
    assert len(back) == 6 and back.points[:, 0].tolist() == [0, 1, 2, 3, 4, 5]
    assert back.pixels[:, 0].tolist() == [0, 1, 2, 4, 5]   # step 3: hand not seen everywhere
    assert len(log.read_text().splitlines()) == 6 and back.next_step == 6
    back.record(np.array([6.0, 0, 0]), None)
    assert log.read_text().splitlines()[-1].startswith('6,')
    assert len(WorkspaceTracker.resume(tmp_path / 'none.csv', 5)) == 0


def test_an_interrupted_run_resumed_equals_an_uninterrupted_one(tmp_path):
    targets = np.array([[0.1, 0, 0], [0.2, 0, 0]])
    cfg = ExperimentConfig(steps=40, targets=2, run_dir=str(tmp_path / 'a'), stage='map')
    whole = run_experiment(cfg, StepPort(), targets, lambda: 1.0, lambda s: None,
                           checkpoint_dir=tmp_path / 'a')

    run_b = tmp_path / 'b'
    run_b.mkdir()
    cfg_b = ExperimentConfig(steps=40, targets=2, run_dir=str(run_b), stage='map')
    with pytest.raises(RuntimeError, match='power loss'):
        run_experiment(cfg_b, StepPort(crash_after=27), targets, lambda: 1.0, lambda s: None,
                       checkpoint_dir=run_b)
    # the controller's last autosave was at step 20: steps 20..26 are done again
    resume = BabbleResume.load(cfg_b, targets, steps_done=20)
    assert resume is not None and len(resume.workspace) == 20
    port = StepPort()
    said = []
    res = run_experiment(cfg_b, port, targets, lambda: 1.0, said.append, resume=resume,
                         checkpoint_dir=run_b)
    assert ('prime',) not in port.calls and ('babble', 20) in port.calls
    assert port.calls.count(('reach',)) == 2                # basic only: baseline restored
    assert res.babble_steps_seen == whole.babble_steps_seen == 40
    assert res.workspace_extent_m == whole.workspace_extent_m
    assert res.workspace_extent_px == whole.workspace_extent_px
    assert [t.untrained_m for t in res.targets] == [t.untrained_m for t in whole.targets]
    assert [t.basic_m for t in res.targets] == [t.basic_m for t in whole.targets]
    assert 'resuming at babbling step 20 of 40 (20 workspace samples kept)' in said
    assert list(res.phase_wall_s) == ['untrained', 'babble', 'basic', 'corrected']
    assert (run_b / 'babble_workspace.csv').read_text() == \
        (tmp_path / 'a' / 'babble_workspace.csv').read_text()


def test_resume_refuses_a_checkpoint_of_another_experiment(tmp_path):
    targets = np.array([[0.1, 0, 0]])
    cfg = ExperimentConfig(steps=10, targets=1, run_dir=str(tmp_path), stage='map')
    assert BabbleResume.load(cfg, targets, 0) is None        # never got to babbling
    with pytest.raises(RuntimeError):
        run_experiment(cfg, StepPort(crash_after=3), targets, lambda: 1.0, lambda s: None,
                       checkpoint_dir=tmp_path)
    with pytest.raises(ValueError, match='another experiment'):
        BabbleResume.load(ExperimentConfig(steps=99, targets=1, run_dir=str(tmp_path)),
                          targets, 0)
    with pytest.raises(ValueError, match='another experiment'):
        BabbleResume.load(cfg, targets + 1, 0)
    with pytest.raises(ValueError, match='holds 11 babbling steps'):
        BabbleResume.load(cfg, targets, 11)


class FailingPort(FakePort):
    """Dies in the middle of babbling, as a node of the graph would."""

    def babble(self, steps, workspace):
        raise RuntimeError('sofm_controller stopped')


def test_checkpoints_keep_the_results_so_far_marked_incomplete(tmp_path):
    cfg = ExperimentConfig(steps=10, targets=2, run_dir=str(tmp_path))
    saved = []

    def checkpoint(results):
        assert not results.complete
        results.write(tmp_path)
        saved.append(ExperimentResults.read(tmp_path))

    targets = np.array([[0.1, 0, 0], [0.2, 0, 0]])
    with pytest.raises(RuntimeError, match='sofm_controller stopped'):
        run_experiment(cfg, FailingPort(), targets, lambda: 0.0, lambda s: None,
                       checkpoint=checkpoint)
    assert len(saved) == 2                                # after each untrained target
    data = json.loads((tmp_path / 'results.json').read_text())
    assert data['complete'] is False
    assert data['targets'][1]['untrained_m'] == pytest.approx(0.2)
    assert data['targets'][1]['basic_m'] is None
    assert 'INCOMPLETE' in (tmp_path / 'results.md').read_text()
    res = run_experiment(cfg, FakePort(), targets, lambda: 0.0, lambda s: None,
                         checkpoint=checkpoint)
    assert len(saved) == 2 + 2 + 1 + 2 + 2 + 2                # untrained, babble, basic, corrected, practice
    assert res.complete
    res.write(tmp_path)
    assert ExperimentResults.read(tmp_path).complete
    assert 'INCOMPLETE' not in (tmp_path / 'results.md').read_text()
