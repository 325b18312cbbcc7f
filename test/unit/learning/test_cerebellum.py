"""The cerebellar set (eq. 5-12): gamma, gamma-hat, neuron choice, memory, termination, variants."""

import numpy as np
import pytest

from softarm_control.learning.cerebellum import (
    CerebellarSet,
    Cerebellum,
    CerebellumConfig,
    TaskEntry,
    TaskMemory,
    Variant,
    normalized_angle,
    signed_wrist_angle,
)
from softarm_core.config import ConfigError

W = np.zeros(2)


# --- gamma (eq. 5) ---------------------------------------------------------------------------

def test_gamma_plane_sign_follows_the_cross_product():
    hand = np.array([1.0, 0.0])
    ccw = np.array([np.cos(0.3), np.sin(0.3)])   # reached by a counter-clockwise wrist turn
    cw = np.array([np.cos(0.3), -np.sin(0.3)])
    assert signed_wrist_angle(ccw, W, hand) == pytest.approx(0.3)
    assert signed_wrist_angle(cw, W, hand) == pytest.approx(-0.3)
    # a wrist whose positive rotation is clockwise in these coordinates (image, v down)
    assert signed_wrist_angle(ccw, W, hand, axis=-1) == pytest.approx(-0.3)


def test_gamma_is_eq5_arccos_magnitude_and_independent_of_lengths():
    rng = np.random.default_rng(3)
    for _ in range(50):
        wrist, hand, target = rng.normal(size=(3, 2))
        p, h = target - wrist, hand - wrist
        expected = np.arccos(np.clip(p @ h / np.linalg.norm(p) / np.linalg.norm(h), -1, 1))
        g = signed_wrist_angle(target, wrist, hand)
        assert abs(g) == pytest.approx(expected, abs=1e-9)
        assert signed_wrist_angle(wrist + 3 * p, wrist, wrist + 0.2 * h) == pytest.approx(g)


def test_gamma_ties_and_degenerate_cases_are_defined():
    hand = np.array([1.0, 0.0])
    assert signed_wrist_angle(np.array([2.0, 0.0]), W, hand) == 0.0      # on the hand's ray
    assert signed_wrist_angle(np.array([-1.0, 0.0]), W, hand) == pytest.approx(np.pi)
    assert signed_wrist_angle(np.array([-1.0, -0.0]), W, hand) == pytest.approx(np.pi)
    assert signed_wrist_angle(W, W, hand) == 0.0                          # target on the wrist
    assert signed_wrist_angle(hand, W, W) == 0.0                          # hand on the wrist
    z = np.array([0, 0, 1.0])
    assert signed_wrist_angle(np.zeros(3), np.zeros(3), np.ones(3), axis=z) == 0.0


def test_gamma_3d_sign_by_the_wrist_axis():
    wrist = np.array([0.1, 0.2, 0.3])
    hand = wrist + np.array([1.0, 0.0, 0.0])
    target = wrist + np.array([np.cos(0.4), np.sin(0.4), 0.2])
    up, down = np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -2.0])
    g_up = signed_wrist_angle(target, wrist, hand, axis=up)
    assert g_up > 0
    assert signed_wrist_angle(target, wrist, hand, axis=down) == pytest.approx(-g_up)
    mag = np.arccos((target - wrist) @ (hand - wrist) / np.linalg.norm(target - wrist))
    assert abs(g_up) == pytest.approx(mag)
    # matches the planar definition when everything lies in the plane normal to the axis
    t2 = np.array([np.cos(-1.0), np.sin(-1.0)])
    assert signed_wrist_angle(np.append(t2, 0), np.zeros(3), np.array([1.0, 0, 0]), axis=up) \
        == pytest.approx(signed_wrist_angle(t2, W, np.array([1.0, 0])))


def test_gamma_bad_input_is_named():
    with pytest.raises(ValueError, match='axis'):
        signed_wrist_angle(np.ones(3), np.zeros(3), np.array([1.0, 0, 0]))
    with pytest.raises(ValueError, match='shape'):
        signed_wrist_angle(np.ones(2), np.zeros(3), np.ones(3), axis=np.ones(3))
    with pytest.raises(ValueError, match='finite'):
        signed_wrist_angle(np.array([np.nan, 0]), W, np.ones(2))
    with pytest.raises(ValueError, match=r'\+1 or -1'):
        signed_wrist_angle(np.ones(2), W, np.array([1.0, 0]), axis=0.5)


# --- gamma-hat (eq. 6) and the neuron (eq. 7) ------------------------------------------------

def test_gamma_hat_maps_minus_pi_pi_onto_unit_interval():
    assert normalized_angle(-np.pi) == 0.0
    assert normalized_angle(0.0) == 0.5
    assert normalized_angle(np.pi) == 1.0
    assert normalized_angle(np.pi / 2) == pytest.approx(0.75)
    with pytest.raises(ValueError):
        normalized_angle(4.0)


def test_nearest_neuron_against_brute_force():
    rng = np.random.default_rng(0)
    cset = CerebellarSet.random(37, rng)
    assert ((cset.phi >= 0) & (cset.phi <= 1)).all()
    for g in rng.uniform(0, 1, 200):
        c = cset.nearest(g)
        assert abs(cset.phi[c] - g) == min(abs(p - g) for p in cset.phi)
    assert CerebellarSet(np.array([0.2, 0.6, 0.6])).nearest(0.59) == 1   # lowest index on a tie
    with pytest.raises(ValueError):
        CerebellarSet(np.array([0.5, 1.5]))


# --- memory (eq. 9) --------------------------------------------------------------------------

def test_memory_hit_within_tolerance_and_miss_outside():
    mem = TaskMemory(3, tolerance=0.01)
    assert mem.lookup(np.array([0.5, 0.5])) is None
    mem.store(TaskEntry(np.array([0.5, 0.5]), 4, np.full(3, 0.2), np.array([0.01, -0.02, 0.0])))
    hit = mem.lookup(np.array([0.505, 0.5]))
    assert hit is not None and hit.neuron == 4
    np.testing.assert_array_equal(hit.correction, [0.01, -0.02, 0.0])
    assert mem.lookup(np.array([0.52, 0.5])) is None
    # the same task stored again replaces, another task is added
    mem.store(TaskEntry(np.array([0.501, 0.5]), 5, np.full(3, 0.3), np.zeros(3)))
    mem.store(TaskEntry(np.array([0.1, 0.9]), 1, np.full(3, 0.1), np.ones(3)))
    assert len(mem) == 2 and mem.lookup(np.array([0.5, 0.5])).neuron == 5
    again = TaskMemory.from_arrays(mem.to_arrays(), 3)
    assert len(again) == 2 and again.lookup(np.array([0.1, 0.9])).neuron == 1
    with pytest.raises(ValueError, match='shape'):
        mem.store(TaskEntry(np.array([0.1, 0.2, 0.3]), 0, np.zeros(3), np.zeros(3)))


# --- the corrector ---------------------------------------------------------------------------

def make(variant: str, **kw) -> Cerebellum:
    kw = {'neurons': 50, **kw}
    cfg = CerebellumConfig(variant=variant, kappa=[0.1, 0.2], seed=1, **kw)
    return Cerebellum(cfg, n_motors=2, extent=1.0)


def test_termination_at_delta_hat():
    # exact in binary: the boundary is sharp; stop_margin 0 is the paper's eq. 12
    cb = make('literal', delta_hat=2.0 ** -7, stop_margin=0.0)
    pr = cb.begin(np.array([0.5, 0.5]), np.full(2, 0.5))
    assert pr.check(np.array([0.5, 0.505]))
    assert pr.check(np.array([0.5, 0.5 + 2.0 ** -7]))   # delta <= delta-hat: psi = 1
    assert not pr.check(np.array([0.5, 0.5 + 2.0 ** -7 + 1e-9]))
    # with a margin psi needs delta <= (1 - margin) delta-hat
    pr = make('literal', delta_hat=2.0 ** -7, stop_margin=0.5).begin(np.array([0.5, 0.5]),
                                                                    np.full(2, 0.5))
    assert pr.check(np.array([0.5, 0.5 + 2.0 ** -8]))
    assert not pr.check(np.array([0.5, 0.5 + 2.0 ** -8 + 1e-9]))


def test_literal_pushes_every_joint_one_way_and_restarts_from_v_s():
    cb = make('literal')
    v_s = np.full(2, 0.5)
    pr = cb.begin(np.array([0.3, 0.3]), v_s)
    for gamma in np.linspace(-3, 3, 20):
        move = pr.next_goal(gamma, 0.05)
        np.testing.assert_array_equal(move.start, v_s)
        v_c = move.goal - v_s
        assert (v_c >= 0).all()
        assert (v_c <= np.array([0.1, 0.2]) + 1e-12).all()   # kappa * e * phi, e, phi <= 1
        pr.finish(False, 1.0, move.goal)


def test_signed_sign_follows_gamma():
    cb = make('signed', neurons=400)
    v_s = np.full(2, 0.5)
    pr = cb.begin(np.array([0.3, 0.3]), v_s)
    up = pr.next_goal(2.5, 0.05).goal - v_s
    pr.finish(False, 1.0, v_s + up)
    down = pr.next_goal(-2.5, 0.05).goal - v_s
    assert (up > 0).all() and (down < 0).all()


def test_accumulating_moves_on_from_the_last_end_best_from_the_best():
    v_s = np.full(2, 0.5)
    acc = make('signed_accumulating').begin(np.array([0.3, 0.3]), v_s)
    m1 = acc.next_goal(2.0, 0.05)
    acc.finish(False, 1.0, m1.goal, delta=0.08)
    assert np.array_equal(acc.start_command(), m1.goal)
    best = make('signed_best').begin(np.array([0.3, 0.3]), v_s)
    m1 = best.next_goal(2.0, 0.05)                  # at V_s: delta 0.05
    best.finish(False, 1.0, m1.goal, delta=0.08)    # worse: undone
    assert np.array_equal(best.start_command(), v_s)
    m2 = best.next_goal(2.0, 0.05)
    best.finish(False, 1.0, m2.goal, delta=0.02)    # better: kept
    assert np.array_equal(best.start_command(), m2.goal)


def test_bipolar_corrections_take_both_signs_per_joint():
    cb = make('bipolar_best')
    v_s = np.full(2, 0.5)
    pr = cb.begin(np.array([0.3, 0.3]), v_s)
    signs = set()
    for _ in range(40):
        move = pr.next_goal(0.3, 0.05)
        signs.add(tuple(np.sign(move.goal - move.start)))
        pr.finish(False, 1.0, move.start, delta=0.05)
    assert {(1, -1), (-1, 1)} <= signs


def test_success_stores_the_correction_and_a_replay_uses_it():
    cb = make('signed_accumulating')
    target, v_s = np.array([0.3, 0.3]), np.full(2, 0.5)
    pr = cb.begin(target, v_s)
    m1 = pr.next_goal(1.0, 0.05)
    pr.finish(False, 1.0, m1.goal, 0.04)
    m2 = pr.next_goal(1.0, 0.04)
    stop = m2.start + 0.5 * (m2.goal - m2.start)
    pr.finish(True, 0.5, stop)
    assert len(cb.memory) == 1
    replay = cb.begin(target + 0.001, v_s)          # within the tolerance: the same task
    assert replay.stored is not None
    np.testing.assert_allclose(replay.next_goal(-2.0, 0.05).goal, stop)
    other = cb.begin(np.array([0.8, 0.1]), v_s)
    assert other.stored is None                     # another task: a new uniform deviate


def test_failed_replay_resumes_practice():
    cb = make('signed_accumulating')
    target, v_s = np.array([0.3, 0.3]), np.full(2, 0.5)
    pr = cb.begin(target, v_s)
    m = pr.next_goal(1.0, 0.05)
    pr.finish(True, 1.0, m.goal)
    replay = cb.begin(target, v_s)
    r1 = replay.next_goal(1.0, 0.05)
    replay.finish(False, 1.0, r1.goal)
    assert replay.stored is None
    assert not np.array_equal(replay.next_goal(1.0, 0.05).goal, r1.goal)


def test_clipping_is_counted_and_warned(caplog):
    cb = make('literal', )
    cb.kappa[:] = 5.0
    pr = cb.begin(np.array([0.3, 0.3]), np.full(2, 0.9))
    with caplog.at_level('WARNING'):
        move = pr.next_goal(2.0, 0.05)
    assert ((move.goal >= 0) & (move.goal <= 1)).all()
    assert cb.clip_count == 1 and 'clipped' in caplog.text


def test_adaptive_kappa_scales_with_the_error():
    cb = make('signed', adaptive_kappa=True, kappa_error_ref=0.05, kappa_scale_min=0.1,
              kappa_scale_max=2.0)
    np.testing.assert_allclose(cb.kappa_for(0.05), [0.1, 0.2])
    np.testing.assert_allclose(cb.kappa_for(0.025), [0.05, 0.1])
    np.testing.assert_allclose(cb.kappa_for(0.0), [0.01, 0.02])
    np.testing.assert_allclose(cb.kappa_for(1.0), [0.2, 0.4])
    np.testing.assert_allclose(make('signed').kappa_for(0.0), [0.1, 0.2])


def test_delta_is_rms_over_cameras_in_scaled_units():
    cfg = CerebellumConfig()
    cb = Cerebellum(cfg, 2, extent=100.0, n_views=2, scale=np.array([640, 480, 640, 480.]))
    t = np.array([0.5, 0.5, 0.5, 0.5])
    h = t + np.array([10 / 640, 0, 10 / 640, 0])    # 10 px off in both cameras
    assert cb.delta(t, h) == pytest.approx(0.1)


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match='variant'):
        CerebellumConfig(variant='nope').validate()
    with pytest.raises(ConfigError, match='kappa'):
        CerebellumConfig(kappa=[0.1, -1]).validate()
    with pytest.raises(ConfigError, match='delta_hat'):
        CerebellumConfig(delta_hat=0).validate()
    with pytest.raises(ConfigError, match='kappa'):
        Cerebellum(CerebellumConfig(kappa=[0.1, 0.1]), n_motors=3, extent=1.0)
    assert Variant.parse('literal') is Variant.LITERAL


def test_metric_space_delta_and_keys():
    """Stereo: distances between triangulated points; a point that cannot be had is inf."""
    lift = {2.0: None}

    def metric(r):
        return None if r[0] in lift else np.array([r[0], r[1], r[0] + r[1]])

    cb = Cerebellum(CerebellumConfig(task_tolerance=0.01), 2, extent=2.0, n_views=2,
                    metric=metric)
    t = np.array([0.5, 0.5, 0.0, 0.0])
    assert cb.delta(t, np.array([0.5, 0.7, 9.0, 9.0])) == pytest.approx(np.sqrt(0.08) / 2.0)
    assert cb.delta(t, np.array([2.0, 0.0, 0.0, 0.0])) == np.inf
    pr = cb.begin(t, np.full(2, 0.5))
    m = pr.next_goal(0.1, 0.05)
    pr.finish(True, 1.0, m.goal)
    np.testing.assert_allclose(cb.memory.targets[0], [0.5, 0.5, 1.0])
    assert cb.begin(np.array([0.51, 0.5, 0, 0]), np.full(2, 0.5)).stored is not None
    unkeyed = cb.begin(np.array([2.0, 0.0, 0, 0]), np.full(2, 0.5))
    m = unkeyed.next_goal(0.1, 0.05)
    unkeyed.finish(True, 1.0, m.goal)
    assert len(cb.memory) == 1      # not storable without a point


# --- jacobian_best: direction from an estimated Jacobian (beyond the paper) ----------------------

A_TRUE = np.array([[0.8, -0.3], [0.2, 0.6]])   # hand point p = A u on a linear toy arm


def _practise_linear(variant: str, target: np.ndarray, v_s: np.ndarray, iterations: int,
                     **kw) -> tuple[Cerebellum, list[float]]:
    """Practise one task on p = A_TRUE u; the deltas after each movement."""
    cb = make(variant, delta_hat=0.005, stop_margin=0.0, **kw)
    pr = cb.begin(target, v_s)
    deltas = []
    for _ in range(iterations):
        start = pr.start_command()
        hand = A_TRUE @ start
        move = pr.next_goal(0.3, cb.delta(target, hand), hand)
        end = A_TRUE @ move.goal
        delta = cb.delta(target, end)
        reached = pr.check(end)
        pr.finish(reached, 1.0, move.goal, delta, end)
        deltas.append(delta)
        if reached:
            break
    return cb, deltas


def test_broyden_learns_a_linear_map_from_movements():
    cb = make('jacobian_best')
    rng = np.random.default_rng(0)
    u = np.full(2, 0.5)
    for _ in range(60):        # each rank-one update corrects J along one direction
        du = rng.normal(scale=0.05, size=2)
        cb.learn_jacobian(du, A_TRUE @ du)
    np.testing.assert_allclose(cb.jacobian, A_TRUE, atol=1e-6)
    # with the true Jacobian, one step within kappa lands on the target (damping aside)
    error = A_TRUE @ np.array([0.02, -0.03])
    step = cb.directed_step(error, cb.kappa)
    np.testing.assert_allclose(A_TRUE @ step, error, rtol=0.05)
    assert cb.directed_step(error, np.full(2, 0.001)).max() <= 0.001 + 1e-12   # capped
    cb.learn_jacobian(np.zeros(2), np.ones(2))            # no movement: nothing learnt
    cb.learn_jacobian(u, np.array([np.nan, 0.0]))         # hand unseen at one end: nothing
    np.testing.assert_allclose(cb.jacobian, A_TRUE, atol=1e-6)


def test_jacobian_practice_reaches_where_random_directions_take_longer():
    """On a linear arm, a target 0.1 away: jacobian_best meets delta-hat within a few
    movements; bipolar_best's random directions need many more (or never, in 30)."""
    target, v_s = A_TRUE @ np.array([0.6, 0.55]), np.full(2, 0.5)
    _, directed = _practise_linear('jacobian_best', target, v_s, 30)
    _, random_ = _practise_linear('bipolar_best', target, v_s, 30)
    assert directed[-1] <= 0.005 and len(directed) <= 8, directed
    assert len(random_) > 2 * len(directed), (directed, random_)


def test_jacobian_estimate_carries_over_to_the_next_task():
    cb, first = _practise_linear('jacobian_best', A_TRUE @ np.array([0.6, 0.55]),
                                 np.full(2, 0.5), 30)
    assert cb.jacobian is not None
    pr = cb.begin(A_TRUE @ np.array([0.45, 0.4]), np.full(2, 0.5))
    hand = A_TRUE @ pr.start_command()
    move = pr.next_goal(0.3, cb.delta(pr.target, hand), hand)
    before = np.linalg.norm(pr.target - hand)
    after = np.linalg.norm(pr.target - A_TRUE @ move.goal)
    assert after < 0.5 * before          # the first movement of a new task is directed


def test_jacobian_config_errors_name_the_key():
    with pytest.raises(ConfigError, match='explore'):
        CerebellumConfig(variant='jacobian_best', explore=-0.1).validate()
    with pytest.raises(ConfigError, match='jacobian_damping'):
        CerebellumConfig(variant='jacobian_best', jacobian_damping=0.0).validate()


def test_ablations_take_out_gamma_and_the_memory():
    """phi_c fixed: the correction no longer depends on gamma; no memory: nothing stored."""
    v_s, target = np.full(2, 0.5), np.array([0.3, 0.3])
    steps = set()
    for gamma in (-2.5, 0.0, 2.5):
        cb = make('bipolar_best', neurons=400, fixed_phi=True)
        steps.add(tuple(np.round(cb.begin(target, v_s).next_goal(gamma, 0.05).goal, 12)))
    assert len(steps) == 1              # the same e draw, the same step whatever gamma
    with_gamma = {tuple(np.round(make('bipolar_best', neurons=400).begin(target, v_s)
                                 .next_goal(g, 0.05).goal, 12)) for g in (-2.5, 0.0, 2.5)}
    assert len(with_gamma) == 3
    cb = make('signed_accumulating', memory=False)
    pr = cb.begin(target, v_s)
    m = pr.next_goal(1.0, 0.05)
    pr.finish(True, 1.0, m.goal)
    assert pr.reached and len(cb.memory) == 0 and cb.begin(target, v_s).stored is None


def test_jacobian_learns_only_from_movements_longer_than_the_noise():
    cb = make('jacobian_best', delta_hat=0.01, learn_min_delta=0.5)
    pr = cb.begin(np.array([0.3, 0.3]), np.full(2, 0.5))
    hand = np.array([0.4, 0.4])
    move = pr.next_goal(0.3, 0.1, hand)
    pr.finish(False, 1.0, move.goal, 0.1, hand + 0.003)   # |dp| 0.0042 < 0.5 delta-hat
    assert cb.jacobian is None
    move = pr.next_goal(0.3, 0.1, hand)
    pr.finish(False, 1.0, move.goal, 0.1, hand + 0.01)
    assert cb.jacobian is not None
