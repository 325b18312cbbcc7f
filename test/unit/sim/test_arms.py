"""The Arm protocol of the simulated arms: layout, servo mapping, determinism, bad input."""

import numpy as np
import pytest

from softarm_core.arms import ARMS
from softarm_msgs.errors import MessageError
from softarm_sim.arms import ArmConfig, load_arm_config, make_arm, reachable_targets

JOINTS = {
    'planar': ('shoulder', 'elbow', 'wrist'),
    'limb3d': ('shoulder_yaw', 'shoulder_pitch', 'elbow', 'wrist'),
    'softarm': ('shoulder_yaw', 'shoulder_pitch', 'elbow', 'wrist_pitch', 'wrist_roll'),
}
CAMERAS = {'planar': ('overhead',), 'limb3d': ('left', 'right'), 'softarm': ('left', 'right')}


@pytest.fixture(scope='module', params=ARMS)
def arm(request):
    a = make_arm(request.param, load_arm_config(request.param))
    yield a
    a.close()


def test_layout(arm):
    assert arm.joint_names == JOINTS[arm.name]
    assert arm.camera_names == CAMERAS[arm.name]
    assert arm.n_motors == len(JOINTS[arm.name])
    arm.reset()
    assert arm.time_ns == 0
    assert set(arm.marker_positions()) == {'hand', 'wrist', 'target'}
    assert arm.joint_angles().shape == arm.joint_velocities().shape == (arm.n_motors,)


def test_unknown_arm_and_camera_are_named():
    with pytest.raises(ValueError, match='unknown arm'):
        make_arm('octopus')
    a = make_arm('planar')
    with pytest.raises(ValueError, match="no camera 'left'"):
        a.camera('left')


@pytest.mark.parametrize('name', ['planar', 'limb3d'])
def test_servo_motor_vector_maps_linearly_onto_joint_ranges(name):
    a = make_arm(name)
    lo, hi = a.joint_range[:, 0], a.joint_range[:, 1]
    for v in (np.full(a.n_motors, 0.25), np.array([0.9, 0.1, 0.6, 0.3])[:a.n_motors]):
        a.apply_motor(v)
        assert a.settle()
        # the servo's gravity droop (limb3d) stays small
        np.testing.assert_allclose(a.joint_angles(), lo + v * (hi - lo), atol=0.03)


def test_hand_is_the_end_of_the_chain(arm):
    arm.reset()
    m = arm.marker_positions()
    assert np.linalg.norm(m['hand'] - m['wrist']) == pytest.approx(
        {'planar': 0.15, 'limb3d': 0.15, 'softarm': 0.20}[arm.name], abs=1e-6)


def _trajectory(arm, seed, commands):
    arm.reset(seed)
    out = []
    for v in commands:
        arm.apply_motor(v)
        for _ in range(20):
            arm.step(5)
            out.append(np.concatenate([arm.joint_angles(), arm.marker_positions()['hand']]))
    return np.array(out)


def test_same_seed_same_trajectory(arm):
    commands = np.random.default_rng(3).uniform(size=(3, arm.n_motors))
    first = _trajectory(arm, 7, commands)
    again = _trajectory(arm, 7, commands)
    np.testing.assert_array_equal(first, again)
    other = make_arm(arm.name, load_arm_config(arm.name))     # a fresh instance too
    np.testing.assert_array_equal(first, _trajectory(other, 7, commands))
    assert np.ptp(first[:, :arm.n_motors], axis=0).max() > 0.1   # it moved


def test_encoder_noise_follows_the_seed():
    a = make_arm('softarm', load_arm_config('softarm'))
    commands = np.full((1, 5), 0.6)
    t1, t2 = _trajectory(a, 1, commands), _trajectory(a, 2, commands)
    assert not np.array_equal(t1[:, :5], t2[:, :5])           # different encoder noise ...
    np.testing.assert_array_equal(t1[:, 5:], t2[:, 5:])       # ... same physics
    # quantized to the 12-bit encoder
    q = a.joint_angles() / (2 * np.pi / 4096)
    np.testing.assert_allclose(q, np.round(q), atol=1e-9)


@pytest.mark.parametrize('bad', [np.array([0.5, 0.5]), np.array([0.5, np.nan, 0.5]),
                                 np.array([0.5, 1.2, 0.5]), np.array([-0.1, 0.5, 0.5])])
def test_bad_motor_vectors_are_rejected_before_the_physics(bad):
    a = make_arm('planar')
    before = a.data.ctrl.copy()
    with pytest.raises(ValueError):
        a.apply_motor(bad)
    np.testing.assert_array_equal(a.data.ctrl, before)


def test_servo_arms_refuse_pressures():
    with pytest.raises(MessageError, match='position servos'):
        make_arm('planar').apply_pressures(np.full((3, 2), 100.0))


def test_settle_reports_a_timeout():
    a = make_arm('planar', ArmConfig(settle_timeout_s=0.05))
    a.apply_motor(np.array([1.0, 0.0, 1.0]))
    assert not a.settle()
    assert a.time_ns == pytest.approx(0.05e9, abs=0.011e9)


def test_place_target(arm):
    arm.place_target(np.array([0.1, 0.2, 0.3]))
    np.testing.assert_array_equal(arm.marker_positions()['target'], [0.1, 0.2, 0.3])
    with pytest.raises(ValueError):
        arm.place_target(np.array([0.1, np.inf, 0.3]))


def test_reachable_targets_are_visible_hand_positions(arm):
    scratch = make_arm(arm.name, load_arm_config(arm.name))
    pts = reachable_targets(scratch, 3, np.random.default_rng(11))
    assert pts.shape == (3, 3)
    for cam_name in arm.camera_names:
        cam = arm.camera(cam_name)
        uv, front = cam.project(pts)
        assert cam.visible(uv, front).all()
    assert np.linalg.norm(pts[0] - pts[1]) > 1e-3
