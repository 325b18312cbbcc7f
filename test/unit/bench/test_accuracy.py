"""bench_accuracy: one recorded babbling run replayed into maps equals babbling each length."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from softarm_control.bench import accuracy as ba
from softarm_control.cli.experiment import make_context, train_map
from softarm_control.experiment.scoring import make_test_targets


def test_prefix_of_a_recording_trains_the_same_map_as_babbling_that_long() -> None:
    args = ba.experiment_args('planar', 'projected', 3, 60, 1)
    rec = ba.record_babbling(make_context(args), 150, progress=False)
    ctx = make_context(args)                         # fresh seeds, as `softarm experiment`
    smap, extent_m, _ = ba.train_on_prefix(ctx, rec, 60)
    direct, babbled = train_map(args, make_context(args))
    np.testing.assert_allclose(smap.weights, direct.weights, rtol=0, atol=1e-12)
    np.testing.assert_allclose(smap.motors, direct.motors, rtol=0, atol=1e-12)
    assert extent_m == float(np.ptp(babbled.hand_positions, axis=0).max())


def test_basic_view_drops_the_jacobians_only() -> None:
    args = ba.experiment_args('planar', 'projected', 3, 40, 1)
    ctx = make_context(args)
    smap, _, _ = ba.train_on_prefix(ctx, ba.record_babbling(ctx, 40, progress=False), 40)
    view = ba.basic_view(smap)
    assert smap.jacobians is not None and view.jacobians is None
    r = np.array([0.5, 0.5])
    s = smap.visual_winner(r)
    np.testing.assert_array_equal(view.reach(r), np.clip(smap.motors[s], 0, 1))


def test_error_row_in_mm_and_success_share() -> None:
    row = ba.error_row(np.array([0.5, 1.0, 2.0, np.nan]), extent_m=0.5, delta_hat=0.01)
    assert row['scored'] == 3
    assert np.isclose(row['mean_mm'], row['mean_pct'] * 5.0)   # 1 % of 0.5 m = 5 mm
    assert np.isclose(row['within_delta_hat'], 2 / 3)


def test_correction_curve_gives_the_error_of_each_reach_with_k_corrections() -> None:
    # no pixel noise, one target, each reach from the same start: the curve's K-th point is
    # exactly the ground truth of a reach with K corrections
    args = ba.experiment_args('planar', 'projected', 3, 200, 1, ['--pixel-noise', '0'])
    ctx = make_context(args)
    smap, extent_m, _ = ba.train_on_prefix(ctx, ba.record_babbling(ctx, 200, progress=False), 200)
    targets = make_test_targets(ctx.scratch_arm, 1, ctx.rngs['targets'])
    curve = ba.correction_curve(ctx, smap, targets, extent_m, 3, progress=False)
    assert curve['k'] == [0, 1, 2, 3] and curve['targets'] == 1
    ctx.config = dataclasses.replace(ctx.config, correction_keep_best=False)
    for k in range(4):
        e = ba.score_map(ctx, smap, targets, extent_m, k, '', progress=False)
        assert curve['mean_pct'][k] == pytest.approx(float(e[0]), abs=1e-9), k
    assert curve['mean_pct'][3] < curve['mean_pct'][0]          # the corrections help
