"""Scoring: workspace extent, error in % of it, summaries, targets, the reach loop."""

from __future__ import annotations

import numpy as np
import pytest

from softarm_control.experiment.scoring import (
    ErrorSummary,
    error_pct,
    make_test_targets,
    score_reaches,
    seed_streams,
    workspace_extent,
)
from softarm_control.vision.observation import ProjectedObserver
from softarm_sim.arms import all_visible, make_arm


def test_workspace_extent_is_the_largest_box_side():
    p = np.array([[0.0, 0.0, 0.0], [1.0, -2.0, 0.5], [0.5, 1.0, 0.2]])
    assert workspace_extent(p) == 3.0
    with pytest.raises(ValueError, match='never moved'):
        workspace_extent(np.ones((5, 3)))
    with pytest.raises(ValueError, match='expected'):
        workspace_extent(np.ones((5, 2)))


def test_error_pct_and_summary():
    e = error_pct(np.array([[0.0, 0, 0], [0.3, 0.4, 0]]), np.zeros((2, 3)), extent_m=2.0)
    np.testing.assert_allclose(e, [0.0, 25.0])
    s = ErrorSummary.of(np.array([1.0, 2.0, 3.0, np.nan]))
    assert (s.mean_error_pct, s.median_error_pct, s.max_error_pct, s.n) == (2.0, 2.0, 3.0, 3)
    assert np.isclose(s.p95_error_pct, 2.9)
    assert set(s.as_dict()) >= {'mean_error_pct', 'median_error_pct', 'p95_error_pct'}


def test_seed_streams_are_disjoint_and_reproducible():
    a, b = seed_streams(7), seed_streams(7)
    draws = {k: g.uniform(size=4) for k, g in a.items()}
    for k, g in b.items():
        np.testing.assert_array_equal(g.uniform(size=4), draws[k])
    assert not np.allclose(draws['babble'], draws['targets'])
    assert not np.allclose(seed_streams(8)['targets'].uniform(size=4), draws['targets'])


def test_targets_are_visible_and_scores_come_from_the_ground_truth_hand():
    arm, scratch = make_arm('planar'), make_arm('planar')
    rng = seed_streams(1)['targets']
    targets = make_test_targets(scratch, 5, rng)
    assert targets.shape == (5, 3) and all_visible(arm, targets).all()
    seen = []
    scores = score_reaches(arm, ProjectedObserver(0.0), targets, extent_m=1.0,
                           reach=lambda r: seen.append(r), progress=False)
    assert len(seen) == 5 and scores.unseen_targets == 0
    # the arm did not move: the error is the distance of the home hand to each target
    home = arm.marker_positions()['hand']
    np.testing.assert_allclose(scores.errors_pct, 100 * np.linalg.norm(targets - home, axis=1))
