"""Babbling on the planar arm: a few hundred steps make the map reach far better than before."""

from __future__ import annotations

import numpy as np
import pytest

from softarm_control.experiment.scoring import (
    make_test_targets,
    score_reaches,
    seed_streams,
    workspace_extent,
)
from softarm_control.learning.babbling import babble
from softarm_control.learning.reaching import reach_with_map
from softarm_control.learning.sofm import MapConfig, MapDims, SensoryMotorMap
from softarm_control.vision.observation import ProjectedObserver, visual_dims
from softarm_sim.arms import make_arm


def _score(arm, smap, observer, targets, extent, corrections=0) -> float:
    scores = score_reaches(arm, observer, targets, extent,
                           lambda r: reach_with_map(arm, smap, observer, r, corrections),
                           progress=False)
    return scores.summary.mean_error_pct


def test_babbling_reduces_reach_error_on_planar():
    arm, scratch = make_arm('planar'), make_arm('planar')
    rngs = seed_streams(3)
    observer = ProjectedObserver(pixel_noise_px=0.5, seed=1)
    targets = make_test_targets(scratch, 30, rngs['targets'])
    dims = MapDims('planar', visual_dims(arm), 3, 3)
    cfg = MapConfig(lattice=[8, 8], steps=400, sigma_start=4.0, sigma_end=0.3, llm=True)
    smap = SensoryMotorMap(cfg, dims)
    untrained = SensoryMotorMap(cfg, dims)
    result = babble(arm, smap, observer, 400, rngs['babble'], progress=False)
    assert result.updates + result.invisible == 400 and result.updates > 350
    assert smap.t == result.updates
    extent = workspace_extent(result.hand_positions)
    assert 0.5 < extent < 3.0  # metres: a planar arm of about a metre and a half across

    before = _score(arm, untrained, observer, targets, extent)
    after = _score(arm, smap, observer, targets, extent)
    corrected = _score(arm, smap, observer, targets, extent, corrections=3)
    assert after < 0.4 * before
    assert corrected < 0.5 * after   # visually guided fine movements with the local Jacobian


def test_babbling_is_reproducible_for_a_seed():
    runs = []
    for _ in range(2):
        arm = make_arm('planar')
        smap = SensoryMotorMap(MapConfig(lattice=[4, 4], steps=20),
                               MapDims('planar', 2, 3, 3))
        babble(arm, smap, ProjectedObserver(seed=2), 20, np.random.default_rng(9), progress=False)
        runs.append(smap.motors.copy())
    np.testing.assert_array_equal(*runs)


def test_reach_trace_and_corrections_need_jacobians():
    arm = make_arm('planar')
    observer = ProjectedObserver(pixel_noise_px=0.0)
    smap = SensoryMotorMap(MapConfig(lattice=[3, 3], llm=True), MapDims('planar', 2, 3, 3))
    r = observer.observe(arm, 'hand')
    trace = reach_with_map(arm, smap, observer, r, corrections=2)
    # a view after every command but the last (the K-th correction needs none)
    assert len(trace.motors) == 3 and len(trace.observed) == 2
    assert all(v is not None for v in trace.observed)
    basic = SensoryMotorMap(MapConfig(lattice=[3, 3]), MapDims('planar', 2, 3, 3))
    with pytest.raises(ValueError, match='local linear maps'):
        reach_with_map(arm, basic, observer, r, corrections=1)
