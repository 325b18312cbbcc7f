"""CorrectedReach: the reach procedure the node and the in-process experiments share."""

from __future__ import annotations

import numpy as np
import pytest

from softarm_control.learning.babbling import babble
from softarm_control.learning.reaching import CorrectedReach
from softarm_control.learning.sofm import MapConfig, MapDims, SensoryMotorMap
from softarm_control.vision.observation import ProjectedObserver
from softarm_sim.arms import make_arm


@pytest.fixture(scope='module')
def trained():
    arm = make_arm('planar')
    smap = SensoryMotorMap(MapConfig(lattice=[8, 8], llm=True), MapDims('planar', 2, 3, 3))
    babble(arm, smap, ProjectedObserver(pixel_noise_px=0.0, seed=3), 400,
           np.random.default_rng(4), progress=False)
    return smap


def _target(seed: int) -> np.ndarray:
    arm = make_arm('planar')
    arm.apply_motor(np.random.default_rng(seed).uniform(0.2, 0.8, 3))
    arm.settle()
    return ProjectedObserver(pixel_noise_px=0.0).observe(arm, 'hand')


def test_k_corrections_follow_the_maps_correction_chain(trained):
    r = _target(11)
    theta = np.zeros(3)
    reach = CorrectedReach(trained, r, theta, corrections=3)
    assert not reach.done
    np.testing.assert_array_equal(reach.command, trained.reach(r))
    hands = [r + 0.05, r + 0.02, r - 0.01]
    expected = reach.command
    for k, hand in enumerate(hands):
        assert reach.observe(hand, theta) is True
        expected = trained.correct(expected, r, hand, theta)
        np.testing.assert_array_equal(reach.command, expected)
        assert reach.made == k + 1
    assert reach.done and len(reach.trace.observed) == 3      # no view after the last one
    with pytest.raises(RuntimeError, match='done'):
        reach.observe(r, theta)


def test_stops_within_tolerance_and_when_blind(trained):
    r = _target(12)
    close = CorrectedReach(trained, r, None, corrections=5, tolerance=0.01)
    assert close.observe(r + 0.005, np.zeros(3)) is False and close.done and close.made == 0
    assert close.observed_error() == pytest.approx(np.linalg.norm([0.005, 0.005]))
    blind = CorrectedReach(trained, r, None, corrections=5)
    assert blind.observe(None, np.zeros(3)) is False and blind.done
    assert blind.observed_error() == float('inf')
    assert CorrectedReach(trained, r, None, corrections=0).done   # the map's answer alone


def test_linear_term_and_bad_arguments(trained):
    r = _target(13)
    s = trained.visual_winner(r)
    np.testing.assert_array_equal(trained.reach(r, linear=False), trained.motors[s])
    basic = SensoryMotorMap(MapConfig(lattice=[3, 3]), MapDims('planar', 2, 3, 3))
    with pytest.raises(ValueError, match='local linear maps'):
        CorrectedReach(basic, r, None, corrections=1)
    for kwargs, match in (({'corrections': -1}, 'corrections'), ({'tolerance': -0.1}, 'tolerance')):
        with pytest.raises(ValueError, match=match):
            CorrectedReach(trained, r, None, **kwargs)


def test_keep_best_views_the_last_correction_and_returns_to_the_best_command(trained):
    r = _target(14)
    theta = np.zeros(3)
    reach = CorrectedReach(trained, r, theta, corrections=2, keep_best=True)
    first = reach.command
    assert reach.observe(r + 0.01, theta) is True and not reach.done      # correction 1
    assert reach.observe(r + 0.03, theta) is True and not reach.done      # correction 2: viewed
    assert reach.made == 2
    assert reach.observe(r + 0.05, theta) is True and reach.done          # worse: go back
    np.testing.assert_array_equal(reach.command, first)                   # the best view's
    assert reach.made == 2 and len(reach.trace.motors) == 4 and reach.returned_to == 0
    assert reach.observed_error() == pytest.approx(np.linalg.norm([0.01, 0.01]))
    with pytest.raises(RuntimeError, match='done'):
        reach.observe(r, theta)


def test_keep_best_keeps_a_last_command_that_is_best_and_returns_when_blind(trained):
    r = _target(15)
    theta = np.zeros(3)
    better = CorrectedReach(trained, r, theta, corrections=1, keep_best=True)
    assert better.observe(r + 0.03, theta) is True
    last = better.command
    assert better.observe(r + 0.01, theta) is False and better.done       # the last is best
    np.testing.assert_array_equal(better.command, last)
    assert better.returned_to is None and len(better.trace.motors) == 2
    blind = CorrectedReach(trained, r, theta, corrections=3, keep_best=True)
    first = blind.command
    assert blind.observe(r + 0.02, theta) is True
    assert blind.observe(None, theta) is True and blind.done              # lost: go back
    np.testing.assert_array_equal(blind.command, first)
    plain = CorrectedReach(trained, r, theta, corrections=3)
    assert plain.observe(r + 0.02, theta) is True
    assert plain.observe(None, theta) is False and plain.done            # without: stays


class _LinearWorld:
    """A map whose every neuron has A_c = gain * J^-1 for a world r = J u + r0 (2-D, 2-D):
    corrections with it shrink the error by (1 - gain) each, along the same direction."""

    def __init__(self, gain: float) -> None:
        from types import SimpleNamespace
        self.J = np.array([[0.8, 0.3], [-0.2, 0.6]])
        self.r0 = np.array([0.1, 0.2])
        self.A = gain * np.linalg.inv(self.J)
        self.jacobians = self.A[None]
        self.config = SimpleNamespace(reach_posture_weight=0.0)

    def hand(self, u: np.ndarray) -> np.ndarray:
        return self.J @ u + self.r0

    def reach(self, r_target, posture=None):
        return np.array([0.5, 0.5])

    def correction_jacobian(self, r_hand, theta):
        return self.A.copy()

    def correct(self, u, r_target, r_hand, theta, jacobian=None):
        jacobian = self.A if jacobian is None else jacobian
        return np.clip(u + jacobian @ (r_target - r_hand), 0.0, 1.0)


def _errors(world: _LinearWorld, secant: bool, corrections: int = 4) -> list[float]:
    r_target = world.hand(np.array([0.62, 0.41]))
    reach = CorrectedReach(world, r_target, None, corrections, secant=secant)
    errors = []
    while True:
        hand = world.hand(reach.command)
        errors.append(float(np.linalg.norm(r_target - hand)))
        if reach.done or not reach.observe(hand, np.zeros(2)):
            return errors


def test_the_secant_update_gives_a_short_step_the_length_its_own_movement_shows():
    world = _LinearWorld(gain=0.5)
    plain, secant = _errors(world, secant=False), _errors(world, secant=True)
    # the map's A_c alone halves the error with every correction
    np.testing.assert_allclose(np.array(plain[1:]) / plain[:-1], 0.5, rtol=1e-9)
    # the first correction is the same; the second, with A refined by the first movement
    # (the residual lies along it), lands on the target
    assert secant[:2] == pytest.approx(plain[:2])
    assert secant[2] < 1e-9 * secant[0] and max(secant[2:]) < 1e-9 * secant[0]


def test_the_secant_update_leaves_an_exact_jacobian_exact():
    world = _LinearWorld(gain=1.0)
    errors = _errors(world, secant=True)
    assert errors[1] < 1e-12 and max(errors[1:]) < 1e-12
