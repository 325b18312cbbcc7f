"""A URDF robot model read into numpy: joints, links' visuals, and forward kinematics.

Only what the package's robot models use (URDF 1.0): `revolute` and `fixed` joints,
`sphere` / `cylinder` / `box` visuals with a material colour. Poses are 4x4 homogeneous
transforms; `rpy` is URDF's fixed-axis roll, pitch, yaw: R = Rz(yaw) Ry(pitch) Rx(roll).
The writer of the package's models is `softarm_sim.urdf`; this reader is what the viewer
draws the arm from, and what the tests check against MuJoCo.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

JOINT_TYPES = ('revolute', 'continuous', 'fixed')


class UrdfError(ValueError):
    """The URDF text cannot be used; the message names the element and what is wrong."""


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of URDF `rpy` (3,) rad: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def matrix_to_rpy(rot: np.ndarray) -> np.ndarray:
    """(3,) URDF rpy of a (3, 3) rotation (the inverse of `rpy_to_matrix`; pitch in
    [-pi/2, pi/2], at the gimbal lock roll = 0)."""
    pitch = float(np.arcsin(np.clip(-rot[2, 0], -1.0, 1.0)))
    if abs(rot[2, 0]) < 1.0 - 1e-12:
        roll = float(np.arctan2(rot[2, 1], rot[2, 2]))
        yaw = float(np.arctan2(rot[1, 0], rot[0, 0]))
    else:   # cos(pitch) = 0: only roll -/+ yaw is determined
        roll = 0.0
        yaw = float(np.arctan2(-rot[0, 1], rot[1, 1]))
    return np.array([roll, pitch, yaw])


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by `angle` rad about the unit vector `axis` (3,) (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def transform(rot: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform of rotation (3, 3) and translation (3,)."""
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = xyz
    return out


def matrix_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion (x, y, z, w) of a rotation matrix (3, 3), w >= 0."""
    m = rot
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    out = np.array(q, dtype=np.float64)
    out /= np.linalg.norm(out)
    return out if out[3] >= 0 else -out


@dataclass(frozen=True)
class Visual:
    """One visual of a link: kind 'sphere' (size = radius,), 'cylinder' (radius, length)
    or 'box' (x, y, z), its pose (4, 4) in the link frame, colour rgba (4,) in [0, 1]."""

    link: str
    kind: str
    size: tuple[float, ...]
    origin: np.ndarray
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Joint:
    """A URDF joint: the child's pose (4, 4) in the parent at angle 0, `axis` (3,) in the
    child frame; limits in rad (revolute), N m and rad/s."""

    name: str
    kind: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float = 0.0
    upper: float = 0.0
    effort: float = 0.0
    velocity: float = 0.0

    def local(self, angle: float) -> np.ndarray:
        """(4, 4) pose of the child in the parent at joint angle `angle` rad."""
        if self.kind == 'fixed':
            return self.origin
        return self.origin @ transform(axis_rotation(self.axis, angle), np.zeros(3))


@dataclass(frozen=True)
class UrdfModel:
    name: str
    root: str
    joints: tuple[Joint, ...]      # parents before children
    visuals: tuple[Visual, ...]

    @property
    def movable(self) -> tuple[Joint, ...]:
        return tuple(j for j in self.joints if j.kind != 'fixed')

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the movable joints (those in joint_states)."""
        return tuple(j.name for j in self.movable)

    @property
    def links(self) -> tuple[str, ...]:
        return (self.root,) + tuple(j.child for j in self.joints)

    def joint_transforms(self, positions: Mapping[str, float]) -> list[tuple[Joint, np.ndarray]]:
        """Every joint with its child's pose (4, 4) in its parent; absent joints at 0 rad."""
        return [(j, j.local(float(positions.get(j.name, 0.0)))) for j in self.joints]

    def link_poses(self, positions: Mapping[str, float]) -> dict[str, np.ndarray]:
        """Pose (4, 4) of every link in the root frame at `positions` (joint name -> rad)."""
        poses = {self.root: np.eye(4)}
        for joint, local in self.joint_transforms(positions):
            poses[joint.child] = poses[joint.parent] @ local
        return poses


def _floats(text: str | None, n: int, where: str, default: str | None = None) -> np.ndarray:
    raw = text if text is not None else default
    if raw is None:
        raise UrdfError(f'{where}: missing')
    try:
        values = np.array([float(v) for v in raw.split()], dtype=np.float64)
    except ValueError:
        raise UrdfError(f'{where}: {raw!r} is not {n} numbers') from None
    if values.shape != (n,) or not np.all(np.isfinite(values)):
        raise UrdfError(f'{where}: {raw!r} is not {n} finite numbers')
    return values


def _origin(elem: ET.Element | None, where: str) -> np.ndarray:
    if elem is None:
        return np.eye(4)
    xyz = _floats(elem.get('xyz'), 3, f'{where} origin xyz', '0 0 0')
    rpy = _floats(elem.get('rpy'), 3, f'{where} origin rpy', '0 0 0')
    return transform(rpy_to_matrix(rpy), xyz)


def _visual(link: str, elem: ET.Element, colours: dict[str, tuple[float, ...]]) -> Visual:
    where = f'link {link!r} visual'
    geometry = elem.find('geometry')
    shape = None if geometry is None or len(geometry) == 0 else geometry[0]
    if shape is None:
        raise UrdfError(f'{where}: no geometry')
    if shape.tag == 'sphere':
        size = (float(_floats(shape.get('radius'), 1, f'{where} sphere radius')[0]),)
    elif shape.tag == 'cylinder':
        size = (float(_floats(shape.get('radius'), 1, f'{where} cylinder radius')[0]),
                float(_floats(shape.get('length'), 1, f'{where} cylinder length')[0]))
    elif shape.tag == 'box':
        size = tuple(float(v) for v in _floats(shape.get('size'), 3, f'{where} box size'))
    else:
        raise UrdfError(f'{where}: geometry {shape.tag!r} is not sphere, cylinder or box')
    rgba: tuple[float, ...] = (0.8, 0.8, 0.8, 1.0)
    material = elem.find('material')
    if material is not None:
        colour = material.find('color')
        if colour is not None:
            rgba = tuple(float(v) for v in _floats(colour.get('rgba'), 4, f'{where} colour'))
        elif material.get('name') in colours:
            rgba = colours[material.get('name', '')]
    return Visual(link, shape.tag, size, _origin(elem.find('origin'), where),
                  (rgba[0], rgba[1], rgba[2], rgba[3]))


def parse_urdf(text: str) -> UrdfModel:
    """The model in URDF `text`; raises UrdfError naming what is wrong."""
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise UrdfError(f'not XML: {exc}') from None
    if robot.tag != 'robot' or not robot.get('name'):
        raise UrdfError('the root element must be <robot name="...">')
    colours = {}
    for material in robot.findall('material'):
        colour = material.find('color')
        if colour is not None:
            colours[material.get('name', '')] = tuple(
                _floats(colour.get('rgba'), 4, f'material {material.get("name")!r}'))
    links = [link.get('name', '') for link in robot.findall('link')]
    if len(set(links)) != len(links) or '' in links:
        raise UrdfError('link names must be present and unique')
    visuals = tuple(_visual(link.get('name', ''), v, colours)
                    for link in robot.findall('link') for v in link.findall('visual'))
    by_child: dict[str, Joint] = {}
    for elem in robot.findall('joint'):
        name, kind = elem.get('name', ''), elem.get('type', '')
        where = f'joint {name!r}'
        if kind not in JOINT_TYPES:
            raise UrdfError(f'{where}: type {kind!r} is not one of {JOINT_TYPES}')
        parent, child = elem.find('parent'), elem.find('child')
        if parent is None or child is None:
            raise UrdfError(f'{where}: needs <parent link=...> and <child link=...>')
        p, c = parent.get('link', ''), child.get('link', '')
        if p not in links or c not in links:
            raise UrdfError(f'{where}: links {p!r} -> {c!r} are not both declared')
        if c in by_child:
            raise UrdfError(f'{where}: link {c!r} already has a parent joint')
        axis = np.zeros(3)
        lower = upper = effort = velocity = 0.0
        if kind != 'fixed':
            axis_elem = elem.find('axis')
            axis = _floats(None if axis_elem is None else axis_elem.get('xyz'), 3,
                           f'{where} axis', '1 0 0')
            if not np.isclose(np.linalg.norm(axis), 1.0, atol=1e-6):
                raise UrdfError(f'{where}: axis {axis.tolist()} is not a unit vector')
            limit = elem.find('limit')
            if kind == 'revolute':
                if limit is None:
                    raise UrdfError(f'{where}: a revolute joint needs <limit>')
                lower, upper, effort, velocity = (
                    float(_floats(limit.get(k), 1, f'{where} limit {k}', '0')[0])
                    for k in ('lower', 'upper', 'effort', 'velocity'))
        by_child[c] = Joint(name, kind, p, c, _origin(elem.find('origin'), where), axis,
                            lower, upper, effort, velocity)
    roots = [link for link in links if link not in by_child]
    if len(roots) != 1:
        raise UrdfError(f'the links must form one tree; roots: {roots}')
    ordered: list[Joint] = []
    frontier = [roots[0]]
    while frontier:      # breadth first from the root: parents before children
        parent = frontier.pop(0)
        for joint in by_child.values():
            if joint.parent == parent:
                ordered.append(joint)
                frontier.append(joint.child)
    if len(ordered) != len(by_child):
        raise UrdfError('the joints contain a cycle')
    names = [j.name for j in ordered]
    if len(set(names)) != len(names):
        raise UrdfError('joint names must be unique')
    return UrdfModel(robot.get('name', ''), roots[0], tuple(ordered), visuals)
