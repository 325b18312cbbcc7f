"""Camera scoring's pure parts: virtual targets on disk, the truth log's stage order."""

import numpy as np
import pytest

from softarm_control.experiment.camera_scoring import (
    TruthLog,
    VirtualTarget,
    held_out_commands,
    load_virtual_targets,
    nearest,
    save_virtual_targets,
    truth_summary,
)


def test_virtual_targets_round_trip_and_lookup(tmp_path):
    ts = [VirtualTarget(np.full(5, 0.1 * i), {'left': np.array([i, 2.0]), 'right': np.array([3.0, i])},
                        np.array([i, 0.5, 1.0]), None if i else np.array([0.0, 0.5, 1.01]))
          for i in range(3)]
    back = load_virtual_targets(save_virtual_targets(tmp_path / 'v.json', ts))
    for a, b in zip(ts, back):
        np.testing.assert_array_equal(a.point, b.point)
        np.testing.assert_array_equal(a.pixels['right'], b.pixels['right'])
    assert back[0].truth is not None and back[1].truth is None
    assert nearest(back, np.array([2.0, 0.5, 1.0])) == 2
    with pytest.raises(ValueError, match='not one of the virtual targets'):
        nearest(back, np.array([2.0, 0.5, 1.1]))
    with pytest.raises(ValueError, match='run stage map first'):
        load_virtual_targets(tmp_path / 'missing.json')


def test_held_out_commands_are_in_range_and_seeded():
    a = [next(g) for g in [held_out_commands(np.random.default_rng(4), 5)] for _ in range(20)]
    b = [next(g) for g in [held_out_commands(np.random.default_rng(4), 5)] for _ in range(20)]
    np.testing.assert_array_equal(a, b)
    assert np.min(a) >= 0.0 and np.max(a) <= 1.0 and np.shape(a) == (20, 5)


def test_truth_log_scores_each_stage_against_the_true_target():
    targets = [np.zeros(3), np.array([1.0, 0, 0])]
    log = TruthLog(targets)
    hand = np.array([0.0, 0.1, 0.0])
    for k, phase in enumerate(['untrained', 'untrained', 'basic', 'basic']):
        log.record(phase, k % 2, hand * (k + 1))
    log.record('practice', 1, np.array([1.0, 0.0, 0.05]))
    errors = log.stage_errors_m()
    np.testing.assert_allclose(errors['untrained'], [0.1, np.hypot(1, 0.2)])
    np.testing.assert_allclose(errors['basic'][0], 0.3)
    assert errors['corrected'] == [None, None]
    assert errors['cerebellar'][0] is None and errors['cerebellar'][1] == pytest.approx(0.05)
    s = truth_summary(errors, extent_m=2.0)
    assert s['basic']['scored_targets'] == 2 and s['cerebellar']['scored_targets'] == 1
    assert s['cerebellar_error_pct'][1] == pytest.approx(2.5)
    assert 'corrected' not in s
