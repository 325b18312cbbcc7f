"""Physics of the McKibben muscle model (softarm_sim.muscle), without MuJoCo."""

import numpy as np
import pytest

from softarm_sim.muscle import (
    McKibben,
    MusclePairs,
    PairGeometry,
    PneumaticsConfig,
    dahl_step,
    step_pressure,
)


def test_force_rises_with_pressure_and_falls_with_contraction():
    m = McKibben(radius_m=0.015)
    pressures = np.linspace(50, 500, 10)
    assert np.all(np.diff(m.force(pressures, 0.1)) > 0)
    eps = np.linspace(-0.02, m.max_contraction - 1e-3, 20)
    assert np.all(np.diff(m.force(300.0, eps)) < 0)
    # linear in pressure (Tondu-Lopez): doubling P doubles F
    assert m.force(400.0, 0.1) == pytest.approx(2 * m.force(200.0, 0.1))


def test_force_is_zero_past_max_contraction_and_never_negative():
    m = McKibben(radius_m=0.015)
    assert 0.25 < m.max_contraction < 0.35          # typical rubbertuator, alpha0 = 20 deg
    eps = np.linspace(m.max_contraction, 1.2, 50)
    assert np.all(m.force(500.0, eps) == 0.0)
    assert m.force(0.0, 0.1) == 0.0
    assert np.all(m.force(300.0, np.linspace(-0.1, 1.5, 200)) >= 0)


def test_force_magnitude_matches_the_closed_form():
    # F = pi r0^2 P (3 cos^2 a - 1) / sin^2 a at zero contraction with k = 1 (Chou-Hannaford)
    m = McKibben(radius_m=0.01, braid_angle_deg=25.0, end_correction=1.0)
    a = np.deg2rad(25.0)
    expected = np.pi * 0.01 ** 2 * 300e3 * (3 * np.cos(a) ** 2 - 1) / np.sin(a) ** 2
    assert m.force(300.0, 0.0) == pytest.approx(expected, rel=1e-9)


def test_pressure_follows_command_first_order_with_rate_limit():
    cfg = PneumaticsConfig(time_constant_s=0.05, max_rate_kpa_s=1000.0, max_kpa=500.0)
    p = np.zeros((1, 2))
    cmd = np.array([[400.0, 10.0]])
    dt = 0.002
    history = []
    for _ in range(1000):
        p = step_pressure(p, cmd, dt, cfg)
        history.append(p.copy())
    h = np.array(history)[:, 0, 0]
    rate = np.diff(h) / dt
    assert rate.max() <= 1000.0 + 1e-9                    # valve limit holds
    assert h[int(0.1 / dt)] == pytest.approx(100.0, rel=0.02)  # rate-limited ramp: 1000 kPa/s
    assert h[-1] == pytest.approx(400.0, abs=0.5)        # reaches the command
    # small steps are first order, not rate-limited: 63 % after one time constant
    q = np.array([[200.0, 200.0]])
    q_cmd = np.array([[210.0, 200.0]])
    for _ in range(int(0.05 / dt)):
        q = step_pressure(q, q_cmd, dt, cfg)
    assert q[0, 0] - 200.0 == pytest.approx(10 * (1 - np.exp(-1)), rel=0.02)


def test_dahl_state_saturates_in_the_direction_of_motion_and_is_rate_independent():
    z = np.zeros(1)
    for _ in range(100):
        z = dahl_step(z, np.array([0.01]), sigma=60.0)
    assert z[0] == pytest.approx(1.0, abs=1e-6)
    # the same total motion in one or in many increments gives the same state
    one = dahl_step(np.zeros(1), np.array([0.02]), 60.0)
    many = np.zeros(1)
    for _ in range(20):
        many = dahl_step(many, np.array([0.001]), 60.0)
    assert one[0] == pytest.approx(many[0], rel=1e-9)
    assert dahl_step(np.array([0.3]), np.array([0.0]), 60.0)[0] == 0.3


def _pair(cfg=None):
    geometry = PairGeometry(np.array([0.015]), np.array([0.30]), np.array([0.0686]),
                            np.array([0.14]), np.array([0.0]))
    return MusclePairs(geometry, cfg or PneumaticsConfig())


def _static_deflection(pairs, total_kpa, load_nm):
    """Angle where the pair's static torque balances an external torque (bisection)."""
    p = np.array([[total_kpa / 2, total_kpa / 2]])
    lo, hi = -0.6, 0.6
    for _ in range(60):
        mid = (lo + hi) / 2
        if pairs.static_torque(p, np.array([mid]))[0] + load_nm > 0:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def test_more_total_pressure_makes_the_joint_stiffer():
    pairs = _pair()
    deflections = [_static_deflection(pairs, s, 10.0) for s in (150.0, 300.0, 600.0)]
    assert deflections[0] > deflections[1] > deflections[2] > 0
    stiffness = [pairs.stiffness(np.array([[s / 2, s / 2]]), np.zeros(1))[0] for s in (150, 300, 600)]
    assert stiffness[0] < stiffness[1] < stiffness[2]
    assert stiffness[2] == pytest.approx(4 * stiffness[0], rel=1e-9)  # linear in total pressure


def test_motor_share_moves_the_equilibrium_monotonically():
    pairs = _pair()
    total = 400.0
    angles = []
    for v in np.linspace(0.1, 0.9, 9):
        p = np.array([[total * v, total * (1 - v)]])
        lo, hi = -1.5, 1.5
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if pairs.static_torque(p, np.array([mid]))[0] > 0 else (lo, mid)
        angles.append(lo)
    assert np.all(np.diff(angles) > 0)


def test_friction_torque_opposes_motion_and_scales_with_pressure():
    pairs = _pair()
    pairs.reset(np.array([[200.0, 200.0]]), np.zeros(1))
    for k in range(1, 30):
        tau = pairs.torque(np.array([0.002 * k]), 0.002)  # moving in +theta
    static = pairs.static_torque(pairs.pressure_kpa, np.array([0.058]))
    assert tau[0] < static[0]                 # friction subtracts while moving up
    f_low = pairs.friction_torque(np.array([[100.0, 100.0]]))
    f_high = pairs.friction_torque(np.array([[300.0, 300.0]]))
    assert f_high[0] == pytest.approx(3 * f_low[0]) and f_low[0] < 0


def test_the_per_step_path_agrees_with_the_documented_laws():
    cfg = PneumaticsConfig()
    pairs = _pair(cfg)
    rng = np.random.default_rng(0)
    for _ in range(20):
        p = rng.uniform(0, 500, (1, 2))
        theta = rng.uniform(-1.5, 1.5, 1)
        eps = pairs.contractions(theta)
        np.testing.assert_allclose(pairs.forces(p, theta), McKibben(0.015).force(p, eps),
                                   rtol=1e-12)
    pairs.reset(np.array([[100.0, 300.0]]), np.zeros(1))
    pairs.command(np.array([[450.0, 0.0]]))
    expected = np.array([[100.0, 300.0]])
    for _ in range(50):
        pairs.torque(np.zeros(1), 0.002)
        expected = step_pressure(expected, np.array([[450.0, 0.0]]), 0.002, cfg)
    np.testing.assert_allclose(pairs.pressure_kpa, expected, rtol=1e-12)


def test_the_per_step_torque_is_the_documented_laws_composed_on_every_joint():
    """`torque` (plain floats, joint by joint) against the array laws it inlines, step by
    step over random commands and motion of three different pairs, past the force's cut-off
    and the supply limits: pressures, friction state and torques agree."""
    cfg = PneumaticsConfig()
    geometry = PairGeometry(np.array([0.015, 0.012, 0.01]), np.array([0.30, 0.25, 0.2]),
                            np.array([0.0686, 0.05, 0.04]), np.array([0.14, 0.1, 0.05]),
                            np.array([0.0, 0.2, -0.3]))
    pairs = MusclePairs(geometry, cfg)
    rng = np.random.default_rng(3)
    theta = rng.uniform(-0.5, 0.5, 3)
    pressure = rng.uniform(0, 500, (3, 2))
    z = np.zeros(3)
    pairs.reset(pressure, theta)
    for step in range(400):
        if step % 50 == 0:     # commands beyond the supply range are clipped by the chambers
            command = rng.uniform(-100, 700, (3, 2))
            pairs.command(command)
        new = theta + rng.normal(0, 0.01, 3) * (step % 7 != 0)   # some steps without motion
        if step == 200:
            new = new + np.array([2.5, -2.5, 0.0])     # past eps_max: the muscle goes slack
        tau = pairs.torque(new, 0.002)
        pressure = step_pressure(pressure, command, 0.002, cfg)
        z = dahl_step(z, new - theta, cfg.dahl_sigma)
        theta = new
        np.testing.assert_allclose(pairs.pressure_kpa, pressure, rtol=1e-12)
        np.testing.assert_allclose(pairs.friction_state, z, rtol=1e-12, atol=1e-15)
        expected = pairs.static_torque(pressure, theta) + pairs.friction_torque(pressure)
        np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)
