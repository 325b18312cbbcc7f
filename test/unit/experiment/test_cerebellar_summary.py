"""The cerebellar stage's JSON figures: success by ground truth, psi = 1 beside it."""

import numpy as np
import pytest

from softarm_control.experiment.cerebellar import VariantRun, _summary, ground_truth_success
from softarm_control.learning.practice import PracticeOutcome


def _run(errors_pct, reached, iterations, final_errors_pct=None, final_reached=None):
    n = len(errors_pct)
    outcomes = [PracticeOutcome(r, i, False, 0.0) for r, i in zip(reached, iterations)]
    final = [PracticeOutcome(r, 3, False, 0.0) for r in (final_reached or [])]
    return VariantRun('x', 'bipolar_best', False, outcomes, np.array(errors_pct, dtype=float),
                      np.full(n, 2.0), final,
                      np.array(final_errors_pct if final_errors_pct is not None
                               else [np.nan] * n, dtype=float), 0.5, 0, 0.01)


def test_success_rate_is_the_ground_truth_share_within_delta_hat():
    # target 0: psi = 1 observed but truly 1.2 % off -> failed; 1: observed and true;
    # 2: the map alone (0 iterations); 3: not seen (NaN) -> failed; 4: psi = 0, truly 0.9 %
    run = _run([1.2, 0.5, 0.8, np.nan, 0.9], [True, True, True, False, False],
               [4, 6, 0, 100, 100])
    s = _summary(run, 100, 0.0)
    assert s['success_rate'] == pytest.approx(3 / 5)
    assert s['observed_success_rate'] == pytest.approx(3 / 5)
    assert s['success_at_0_iterations'] == pytest.approx(1 / 5)
    assert s['median_iterations'] == pytest.approx(6.0)      # over 6, 0, 100
    assert s['p95_final_error_pct'] == pytest.approx(np.percentile([1.2, 0.5, 0.8, 0.9], 95))
    run.errors_pct[4] = 1.0001
    assert _summary(run, 100, 0.0)['success_rate'] == pytest.approx(2 / 5)


def test_continued_success_is_ground_truth_against_its_own_threshold():
    # target 1 unseen: no continued outcome, counted failed
    run = _run([0.5, np.nan, 0.8], [True, False, True], [1, 100, 2],
               final_errors_pct=[0.25, np.nan, 0.4], final_reached=[True, True])
    s = _summary(run, 100, 0.003)
    assert s['continued_success_rate'] == pytest.approx(1 / 3)
    assert s['continued_observed_success_rate'] == pytest.approx(1.0)
    assert s['continued_median_iterations'] == pytest.approx(3.0)


def test_not_scored_is_failed():
    np.testing.assert_array_equal(ground_truth_success(np.array([np.nan, 1.0, 0.99]), 0.01),
                                  [False, True, True])


def test_ablation_runs_take_out_one_part_each():
    from softarm_control.experiment.cerebellar import ablations
    from softarm_control.learning.cerebellum import CerebellumConfig
    base = CerebellumConfig(variant='jacobian_best')
    got = dict(ablations([('jacobian_best', base)]))
    assert list(got) == ['jacobian_best phi fixed', 'jacobian_best kappa adaptive',
                         'jacobian_best no memory']
    assert got['jacobian_best phi fixed'].fixed_phi and not base.fixed_phi
    assert got['jacobian_best kappa adaptive'].adaptive_kappa
    assert not got['jacobian_best no memory'].memory
    assert dict(ablations([('x', CerebellumConfig(adaptive_kappa=True))]))['x kappa fixed'] \
        .adaptive_kappa is False
