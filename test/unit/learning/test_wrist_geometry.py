"""gamma from what the controller sees, on the simulated arms: its sign is the wrist's
rotation direction (a small positive wrist command turns the hand towards the target exactly
when gamma > 0), in the planar arm's image and from the stereo pair of the 3-D limb."""

import numpy as np
import pytest

from softarm_control.learning.movement import ServoPostureCommand, move_to
from softarm_control.learning.wrist_geometry import WristGeometry, default_wrist_joint
from softarm_control.vision.observation import ProjectedObserver
from softarm_sim.arms import make_arm, model_path


@pytest.mark.parametrize('name', ['planar', 'limb3d'])
def test_gamma_sign_is_the_wrist_rotation_direction(name):
    arm = make_arm(name)
    observer = ProjectedObserver(pixel_noise_px=0.0)
    geometry = WristGeometry.for_arm(arm, model_path(name))
    rng = np.random.default_rng(4)
    checked = 0
    for _ in range(12):
        u = rng.uniform(0.2, 0.8, arm.n_motors)
        move_to(arm, u)
        hand = arm.marker_positions()['hand']
        offset = rng.normal(0, 0.08, 3)
        if name == 'planar':
            offset[2] = 0.0                 # targets in the arm's plane
        arm.place_target(hand + offset)
        r = {o: observer.observe(arm, o) for o in ('target', 'wrist', 'hand')}
        if any(v is None for v in r.values()):
            continue
        gamma = geometry.gamma(r['target'], r['wrist'], r['hand'], arm.joint_angles())
        u2 = u.copy()
        u2[-1] += 0.02                      # the wrist is the last joint of both arms
        move_to(arm, u2)
        moved = arm.marker_positions()['hand'] - hand
        towards = moved @ (arm.marker_positions()['target'] - hand)
        if abs(gamma) > 0.05 and abs(towards) > 1e-6:
            assert np.sign(gamma) == np.sign(towards), (gamma, towards)
            checked += 1
    assert checked >= 6


def test_wrist_joint_default_and_servo_hold():
    assert default_wrist_joint(['shoulder', 'elbow', 'wrist']) == 'wrist'
    softarm = ['shoulder_yaw', 'elbow', 'wrist_pitch', 'wrist_roll']
    assert default_wrist_joint(softarm) == 'wrist_pitch'
    with pytest.raises(ValueError, match='wrist'):
        default_wrist_joint(['a', 'b'])
    arm = make_arm('planar')
    hold = ServoPostureCommand.for_model(model_path('planar'), arm.joint_names)
    u = np.array([0.3, 0.6, 0.8])
    move_to(arm, u)
    np.testing.assert_allclose(hold(arm.joint_angles()), u, atol=0.01)
