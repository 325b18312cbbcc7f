"""The URDF of every arm matches its MJCF: forward kinematics at random angles (an independent
URDF implementation, yourdfpy, and the package's own reader), joint names, axes, limits."""

import io

import mujoco
import numpy as np
import pytest
import yourdfpy

from softarm_core.arms import ARMS
from softarm_core.urdf import (
    UrdfError,
    axis_rotation,
    matrix_to_quaternion,
    matrix_to_rpy,
    parse_urdf,
    rpy_to_matrix,
)
from softarm_sim.arms import MARKER_GEOMS, make_arm
from softarm_sim.urdf import arm_urdf, urdf_of_arm

# Axes as the MJCF files state them (body frames), joint_states order.
AXES = {
    'planar': {'shoulder': (0, 0, 1), 'elbow': (0, 0, 1), 'wrist': (0, 0, 1)},
    'limb3d': {'shoulder_yaw': (0, 0, 1), 'shoulder_pitch': (1, 0, 0), 'elbow': (1, 0, 0),
               'wrist': (1, 0, 0)},
    'softarm': {'shoulder_yaw': (0, 0, 1), 'shoulder_pitch': (1, 0, 0), 'elbow': (1, 0, 0),
                'wrist_pitch': (1, 0, 0), 'wrist_roll': (0, 1, 0)},
}
SAMPLES = 25
TOL_M = 1e-3     # the requirement; the agreement is at round-off in fact


@pytest.fixture(scope='module', params=ARMS)
def arm_and_urdf(request):
    arm = make_arm(request.param)
    yield arm, urdf_of_arm(arm)
    arm.close()


def _random_postures(arm, rng):
    lo, hi = arm.joint_range[:, 0], arm.joint_range[:, 1]
    return lo + rng.uniform(0.0, 1.0, (SAMPLES, arm.n_motors)) * (hi - lo)


def _mujoco_markers(arm, q):
    arm.data.qpos[arm._qadr] = q
    mujoco.mj_kinematics(arm.model, arm.data)
    return {g: arm.data.geom_xpos[arm.model.geom(g).id].copy() for g in MARKER_GEOMS.values()}


def test_joint_names_axes_and_limits(arm_and_urdf):
    arm, text = arm_and_urdf
    model = parse_urdf(text)
    movable = {j.name: j for j in model.movable}
    assert set(movable) == set(arm.joint_names)           # the names in joint_states
    for i, name in enumerate(arm.joint_names):
        joint = movable[name]
        assert joint.kind == 'revolute'
        np.testing.assert_allclose(joint.axis, AXES[arm.name][name], atol=1e-12)
        np.testing.assert_allclose([joint.lower, joint.upper], arm.joint_range[i], atol=1e-9)
        assert joint.effort > 0 and joint.velocity > 0
    # The ROS-side reader sees the same.
    urdf = yourdfpy.URDF.load(io.StringIO(text), load_meshes=False, build_collision_scene_graph=False,
                              load_collision_meshes=False)
    assert set(urdf.actuated_joint_names) == set(arm.joint_names)
    for name in arm.joint_names:
        joint = urdf.joint_map[name]
        np.testing.assert_allclose(joint.axis, AXES[arm.name][name], atol=1e-12)
        np.testing.assert_allclose([joint.limit.lower, joint.limit.upper],
                                   arm.joint_range[arm.joint_names.index(name)], atol=1e-9)


def test_forward_kinematics_matches_mujoco(arm_and_urdf):
    arm, text = arm_and_urdf
    rng = np.random.default_rng(7)
    urdf = yourdfpy.URDF.load(io.StringIO(text), load_meshes=False, build_collision_scene_graph=False,
                              load_collision_meshes=False)
    ours = parse_urdf(text)
    worst = 0.0
    for q in _random_postures(arm, rng):
        truth = _mujoco_markers(arm, q)
        cfg = dict(zip(arm.joint_names, q))
        urdf.update_cfg(cfg)
        poses = ours.link_poses(cfg)
        for link, xyz in truth.items():
            independent = urdf.get_transform(link, 'world')[:3, 3]
            worst = max(worst, float(np.linalg.norm(independent - xyz)),
                        float(np.linalg.norm(poses[link][:3, 3] - xyz)))
    assert worst < TOL_M, f'{arm.name}: URDF marker {worst * 1e3:.3f} mm from MuJoCo'
    arm.reset()


def test_camera_frames_are_the_published_poses(arm_and_urdf):
    arm, text = arm_and_urdf
    poses = parse_urdf(text).link_poses({})
    for cam in arm.camera_names:
        model = arm.camera(cam)
        np.testing.assert_allclose(poses[f'{cam}_optical'][:3, 3], model.position, atol=1e-9)
        np.testing.assert_allclose(poses[f'{cam}_optical'][:3, :3], model.rotation, atol=1e-9)


def test_without_cameras_for_the_real_arm():
    links = parse_urdf(arm_urdf('softarm', cameras=False)).links
    assert 'hand_marker' in links and not any(link.endswith('_optical') for link in links)


def test_rpy_follows_the_urdf_convention():
    # URDF: roll about x, then pitch about y, then yaw about z, all fixed axes.
    r, p, y = 0.3, -0.7, 1.9
    expected = axis_rotation(np.array([0, 0, 1.0]), y) @ axis_rotation(np.array([0, 1.0, 0]), p) \
        @ axis_rotation(np.array([1.0, 0, 0]), r)
    np.testing.assert_allclose(rpy_to_matrix([r, p, y]), expected, atol=1e-12)
    rng = np.random.default_rng(3)
    for _ in range(50):
        rot = rpy_to_matrix(rng.uniform(-np.pi, np.pi, 3))
        np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(rot)), rot, atol=1e-9)
    locked = rpy_to_matrix([0.4, np.pi / 2, -0.2])
    np.testing.assert_allclose(rpy_to_matrix(matrix_to_rpy(locked)), locked, atol=1e-9)


def test_quaternion_of_a_matrix():
    rng = np.random.default_rng(4)
    for _ in range(50):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0, np.pi)
        x, y, z, w = matrix_to_quaternion(axis_rotation(axis, angle))
        np.testing.assert_allclose([x, y, z], np.sin(angle / 2) * axis, atol=1e-9)
        assert w == pytest.approx(np.cos(angle / 2), abs=1e-9)


@pytest.mark.parametrize('text, says', [
    ('<robot/>', 'robot name'),
    ('<robot name="r"><link name="a"/><link name="b"/></robot>', 'one tree'),
    ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="prismatic">'
     '<parent link="a"/><child link="b"/></joint></robot>', 'prismatic'),
    ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
     '<parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint></robot>', 'limit'),
    ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
     '<parent link="a"/><child link="b"/><axis xyz="0 0 2"/><limit effort="1" velocity="1"/>'
     '</joint></robot>', 'unit vector'),
    ('not xml', 'not XML'),
])
def test_bad_urdf_is_named(text, says):
    with pytest.raises(UrdfError, match=says):
        parse_urdf(text)
