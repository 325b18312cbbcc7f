"""The URDF of a simulated arm, generated from its MJCF (`softarm_sim/models/<arm>.xml`).

One source of truth: the kinematics, limits and looks come from the compiled MuJoCo model, so
the URDF a ROS user sees in RViz (robot_state_publisher on `robot_description` and
`joint_states`) is the arm the simulator moves. The tests check the two against each other.

What maps to what:
- the world body -> link `world` (names.WORLD_FRAME), with the pedestal / base geoms;
- every body that has a hinge joint, or hangs below one -> a link of the body's name, joined
  to its parent by a `revolute` joint of the MJCF joint's name (or `fixed` without one);
  the joint origin is the body's pose in its parent, the axis the MJCF axis (body frame);
- marker geoms -> links `hand_marker`, `wrist_marker` (fixed), the ground-truth points;
- cameras (optional) -> links `<cam>_optical` (fixed, optical convention: x right, y down,
  z forward), the frame_id of every image, at the pose the simulator publishes;
- capsules -> a cylinder and two spheres (URDF 1.0 has no capsule); planes are left out.
Limits: lower / upper = the MJCF joint range. MJCF bounds neither torque nor speed, so
`effort` is what the actuation can exert at most (position servo: kp x the joint's span;
muscle pair: one chamber at max_kpa, the other vented, the best angle in the range) and
`velocity` the speed at which the joint's viscous damping absorbs that effort.
Not modelled in the URDF: inertias (the MJCF stays the dynamics model) and the target.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from softarm_core.urdf import matrix_to_rpy
from softarm_msgs import names
from softarm_sim.arms import MARKER_GEOMS, MujocoArm, ServoArm, SoftArm, make_arm

WORLD_LINK = names.WORLD_FRAME
MARKER_LINKS = {geom: geom for geom in MARKER_GEOMS.values()}   # link name = geom name


def _fmt(values: np.ndarray | list[float]) -> str:
    # Round-off below 1e-12 (e.g. 4e-17 from a quaternion) and -0 print as 0.
    return ' '.join(f'{(0.0 if abs(float(v)) < 1e-12 else float(v)):.12g}' for v in values)


def _quat_matrix(quat: np.ndarray) -> np.ndarray:
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, np.asarray(quat, dtype=np.float64))
    return out.reshape(3, 3)


def _origin(parent: ET.Element, pos: np.ndarray, rot: np.ndarray) -> None:
    ET.SubElement(parent, 'origin', xyz=_fmt(pos), rpy=_fmt(matrix_to_rpy(rot)))


def effort_limits(arm: MujocoArm) -> np.ndarray:
    """(m,) N m: the most torque each joint's actuation can exert (see module docstring)."""
    m = arm.model
    if isinstance(arm, ServoArm):
        span = m.actuator_ctrlrange[:, 1] - m.actuator_ctrlrange[:, 0]
        return m.actuator_gainprm[:, 0] * span
    if isinstance(arm, SoftArm):
        pairs = arm.muscle_pairs()
        p_max = arm.pneumatics.max_kpa
        best = np.zeros(arm.n_motors)
        for s in np.linspace(0.0, 1.0, 201):
            theta = arm.joint_range[:, 0] + s * (arm.joint_range[:, 1] - arm.joint_range[:, 0])
            for chambers in ((p_max, 0.0), (0.0, p_max)):
                p = np.tile(np.array(chambers), (arm.n_motors, 1))
                best = np.maximum(best, np.abs(pairs.static_torque(p, theta)))
        return best
    raise TypeError(f'no effort model for {type(arm).__name__}')


def _geom_visuals(link: ET.Element, m: mujoco.MjModel, g: int, pos: np.ndarray,
                  rot: np.ndarray) -> None:
    """URDF visuals of geom g at pose (pos, rot) in the link frame; planes are skipped."""
    kind, size = int(m.geom_type[g]), m.geom_size[g]
    material = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MATERIAL, int(m.geom_matid[g])) \
        if m.geom_matid[g] >= 0 else None
    shapes: list[tuple[str, dict[str, str], np.ndarray]] = []
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        shapes.append(('sphere', {'radius': _fmt([size[0]])}, pos))
    elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        shapes.append(('cylinder', {'radius': _fmt([size[0]]), 'length': _fmt([2 * size[1]])},
                       pos))
    elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        shapes.append(('cylinder', {'radius': _fmt([size[0]]), 'length': _fmt([2 * size[1]])},
                       pos))
        for end in (-1.0, 1.0):     # the caps, along the geom's z
            shapes.append(('sphere', {'radius': _fmt([size[0]])}, pos + end * size[1] * rot[:, 2]))
    elif kind == mujoco.mjtGeom.mjGEOM_BOX:
        shapes.append(('box', {'size': _fmt(2 * size[:3])}, pos))
    else:
        return
    for tag, attrs, at in shapes:
        visual = ET.SubElement(link, 'visual')
        _origin(visual, at, rot)
        ET.SubElement(ET.SubElement(visual, 'geometry'), tag, **attrs)
        if material:
            ET.SubElement(visual, 'material', name=material)


def _materials(robot: ET.Element, m: mujoco.MjModel) -> None:
    for i in range(m.nmat):
        material = ET.SubElement(robot, 'material',
                                 name=mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MATERIAL, i))
        ET.SubElement(material, 'color', rgba=_fmt(m.mat_rgba[i]))


def _arm_bodies(m: mujoco.MjModel) -> list[int]:
    """Bodies of the arm, parents first: jointed ones and everything below them."""
    inside = np.zeros(m.nbody, dtype=bool)
    for b in range(1, m.nbody):    # MuJoCo numbers bodies parents first
        inside[b] = (m.body_jntnum[b] > 0 and m.body_mocapid[b] < 0) or inside[m.body_parentid[b]]
    return [b for b in range(1, m.nbody) if inside[b]]


def urdf_of_arm(arm: MujocoArm, cameras: bool = True) -> str:
    """The URDF (text) of `arm`; `cameras`: include the `<cam>_optical` frames."""
    m = arm.model
    robot = ET.Element('robot', name=arm.name)
    robot.append(ET.Comment(f' Generated from softarm_sim/models/{arm.name}.xml by '
                            'softarm_sim.urdf: do not edit '))
    _materials(robot, m)
    bodies = _arm_bodies(m)
    effort = dict(zip(arm.joint_names, effort_limits(arm)))
    marker_geoms = set(MARKER_LINKS)
    links = {0: ET.SubElement(robot, 'link', name=WORLD_LINK)}
    for g in np.flatnonzero(m.geom_bodyid == 0):
        _geom_visuals(links[0], m, int(g), m.geom_pos[g], _quat_matrix(m.geom_quat[g]))
    for b in bodies:
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)
        links[b] = ET.SubElement(robot, 'link', name=name)
        if m.body_jntnum[b] > 1:
            raise ValueError(f'body {name!r} has {m.body_jntnum[b]} joints: one per body only')
        parent = int(m.body_parentid[b])
        if parent != 0 and parent not in links:
            raise ValueError(f'body {name!r} hangs below a body that is not part of the arm')
        joint = ET.SubElement(robot, 'joint')
        if m.body_jntnum[b] == 1:
            j = int(m.body_jntadr[b])
            if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE or np.any(m.jnt_pos[j] != 0):
                raise ValueError(f'joint of body {name!r}: only hinges at the body origin map')
            jname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
            joint.set('name', jname)
            joint.set('type', 'revolute')
        else:
            joint.set('name', f'{name}_fixed')
            joint.set('type', 'fixed')
        ET.SubElement(joint, 'parent',
                      link=mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, parent) or WORLD_LINK)
        ET.SubElement(joint, 'child', link=name)
        _origin(joint, m.body_pos[b], _quat_matrix(m.body_quat[b]))
        if m.body_jntnum[b] == 1:
            ET.SubElement(joint, 'axis', xyz=_fmt(m.jnt_axis[j]))
            damping = float(m.dof_damping[m.jnt_dofadr[j]])
            tau = float(effort[jname])
            ET.SubElement(joint, 'limit', lower=_fmt([m.jnt_range[j, 0]]),
                          upper=_fmt([m.jnt_range[j, 1]]), effort=_fmt([tau]),
                          velocity=_fmt([tau / damping if damping > 0 else 0.0]))
            ET.SubElement(joint, 'dynamics', damping=_fmt([damping]),
                          friction=_fmt([m.dof_frictionloss[m.jnt_dofadr[j]]]))
        for g in np.flatnonzero(m.geom_bodyid == b):
            gname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(g))
            pos, rot = m.geom_pos[g], _quat_matrix(m.geom_quat[g])
            if gname in marker_geoms:
                marker = ET.SubElement(robot, 'link', name=MARKER_LINKS[gname])
                _geom_visuals(marker, m, int(g), np.zeros(3), np.eye(3))
                fixed = ET.SubElement(robot, 'joint', name=f'{gname}_fixed', type='fixed')
                ET.SubElement(fixed, 'parent', link=name)
                ET.SubElement(fixed, 'child', link=MARKER_LINKS[gname])
                _origin(fixed, pos, rot)
            else:
                _geom_visuals(links[b], m, int(g), pos, rot)
    if cameras:
        for cam in arm.camera_names:
            model = arm.camera(cam)       # world-fixed cameras: the pose at any time
            frame = names.optical_frame(cam)
            ET.SubElement(robot, 'link', name=frame)
            fixed = ET.SubElement(robot, 'joint', name=f'{frame}_fixed', type='fixed')
            ET.SubElement(fixed, 'parent', link=WORLD_LINK)
            ET.SubElement(fixed, 'child', link=frame)
            _origin(fixed, model.position, model.rotation)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'


def arm_urdf(name: str, cameras: bool = True) -> str:
    """The URDF of the simulated arm `name` ('planar', 'limb3d', 'softarm')."""
    arm = make_arm(name)
    try:
        return urdf_of_arm(arm, cameras)
    finally:
        arm.close()
