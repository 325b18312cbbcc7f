"""The SoftArm in MuJoCo: muscle-driven joints with hysteresis, gravity sag, stiffness, limits."""

import numpy as np
import pytest

from softarm_msgs.convert import motor_to_pressures
from softarm_msgs.errors import MessageError
from softarm_sim.arms import ArmConfig, make_arm
from softarm_sim.muscle import PneumaticsConfig

ENCODER_STEP = 2 * np.pi / 4096


@pytest.fixture
def arm():
    return make_arm('softarm')


def _go(arm, motor):
    arm.apply_motor(motor)
    assert arm.settle(), f'did not settle for {motor}'
    return arm.true_joint_angles()


@pytest.mark.parametrize('joint', [1, 2, 3])
def test_ramp_up_then_down_leaves_angle_hysteresis(arm, joint):
    base = np.full(5, 0.5)
    ramp = np.linspace(0.2, 0.8, 7)
    up, down = [], []
    for v in ramp:
        base[joint] = v
        up.append(_go(arm, base)[joint])
    for v in ramp[::-1]:
        base[joint] = v
        down.append(_go(arm, base)[joint])
    down = down[::-1]
    gap = np.array(down) - np.array(up)
    # coming down from above it stays higher: friction opposes the return
    assert gap[1:-1].min() > 0
    assert gap[3] > 5 * ENCODER_STEP          # measurable by the encoders (7.7 mrad)


def test_agonist_pressure_ramp_up_then_down_leaves_angle_hysteresis(arm):
    pressures = np.full((5, 2), 200.0)
    ramp = np.linspace(100.0, 300.0, 9)
    angles = {}
    for direction, values in (('up', ramp), ('down', ramp[::-1])):
        for p in values:
            pressures[2, 0] = p                 # elbow agonist; antagonist stays at 200 kPa
            arm.apply_pressures(pressures)
            assert arm.settle()
            angles[direction, p] = arm.true_joint_angles()[2]
    assert angles['up', 300.0] - angles['up', 100.0] > 0.3       # the ramp moves the elbow
    gap = angles['down', 200.0] - angles['up', 200.0]
    assert gap > 5 * ENCODER_STEP


def test_gravity_load_changes_the_posture_of_the_same_command(arm):
    v = np.full(5, 0.5)
    v[2] = 0.0                                 # forearm stretched out: large moment
    stretched = _go(arm, v)[1]
    arm.reset()
    v[2] = 1.0                                 # forearm folded in: smaller moment
    folded = _go(arm, v)[1]
    assert folded - stretched > 0.01           # shoulder sags more under the longer lever
    arm.reset()
    no_gravity = make_arm('softarm')
    no_gravity.model.opt.gravity[:] = 0.0
    no_gravity.reset()
    v[2] = 0.0
    assert _go(no_gravity, v)[1] - stretched > 0.03


def test_more_co_contraction_makes_the_arm_stiffer_against_gravity():
    sag = []
    for stiffness in (200.0, 450.0):
        a = make_arm('softarm', ArmConfig(pneumatics=PneumaticsConfig(stiffness_kpa=stiffness)))
        a.model.opt.gravity[:] = 0.0
        v = np.full(5, 0.5)
        v[2] = 0.1
        unloaded = _go(a, v)[1]
        a.reset()
        a.model.opt.gravity[:] = (0, 0, -9.81)
        sag.append(unloaded - _go(a, v)[1])
    assert sag[0] > sag[1] > 0
    assert sag[0] > 1.5 * sag[1]


def test_random_commands_settle_within_three_simulated_seconds(arm):
    rng = np.random.default_rng(4)
    for _ in range(8):
        t0 = arm.time_ns
        arm.apply_motor(rng.uniform(size=5))
        assert arm.settle(timeout_s=3.0)
        assert (arm.time_ns - t0) / 1e9 < 3.0


def test_apply_motor_goes_through_the_co_contraction_mapping(arm):
    v = np.array([0.1, 0.3, 0.5, 0.7, 0.9])
    arm.apply_motor(v)
    np.testing.assert_allclose(arm.command_kpa, motor_to_pressures(v, 400.0, 500.0))
    arm.step(500)
    np.testing.assert_allclose(arm.pressures_kpa, arm.command_kpa, atol=0.5)


@pytest.mark.parametrize('bad, match', [
    (np.full((4, 2), 100.0), 'shape 5x2'),
    (np.full((5, 3), 100.0), 'shape 5x2'),
    (np.full(10, 100.0), 'shape 5x2'),
    (np.array([[100.0, np.nan]] + [[100.0, 100.0]] * 4), 'NaN'),
    (np.array([[100.0, 100.0]] * 4 + [[100.0, 600.0]]), r'pressures_kpa\[4, 1\] = 600.*wrist_roll, antagonist'),
    (np.array([[-5.0, 100.0]] + [[100.0, 100.0]] * 4), r'pressures_kpa\[0, 0\]'),
])
def test_bad_pressures_are_rejected_and_never_reach_the_physics(arm, bad, match):
    arm.apply_pressures(np.full((5, 2), 150.0))
    with pytest.raises(MessageError, match=match):
        arm.apply_pressures(bad)
    np.testing.assert_array_equal(arm.command_kpa, np.full((5, 2), 150.0))
