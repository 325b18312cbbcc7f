"""Conversions between numpy arrays and the standard messages of the contract.

Every `*_from_msg` validates what it reads and raises `MessageError` naming the field that
is wrong (layout, length, NaN/inf, unknown joint names, encoding). Every `*_to_msg` validates
what it is given in the same way, so a bad array never goes on the wire. Commands
(`motor_from_msg`, `pressures_from_msg`) are read as ROS users send them: plain `data` of the
right length with an empty layout (forward_command_controller's convention), or with our
layout; a layout that contradicts is an error.

Times are integer nanoseconds internally (`stamp_ns`), never floats, so stamps survive a
round trip exactly.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped, Pose, PoseStamped, Quaternion
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension

from softarm_msgs.babble import BabbleStepEvent
from softarm_msgs.errors import MessageError
from softarm_msgs.practice import PracticeEvent
from softarm_msgs.reach import ReachEvent

#: dimension labels of the pressure layout (paper: an agonist/antagonist pair per joint).
PRESSURE_DIMS = ('joint', 'chamber')
CHAMBERS = ('agonist', 'antagonist')
MOTOR_DIM = 'motor'
#: dimension labels of a lattice in one camera: one `lattice` per lattice axis, then `uv`.
LATTICE_DIM, PIXEL_DIM = 'lattice', 'uv'


# --- time ------------------------------------------------------------------------------------

def stamp_to_ns(stamp: Time) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def valid_stamp_ns(stamp: Time, field: str = 'header.stamp') -> int:
    """`stamp_to_ns` of a stamp that can be a time of this graph: not negative, nanosec below
    one second (builtin_interfaces/Time), else MessageError."""
    if stamp.sec < 0 or stamp.nanosec >= 1_000_000_000:
        raise MessageError(f'{field}: {stamp.sec} s {stamp.nanosec} ns is not a valid time '
                           '(negative, or nanosec >= 1e9)')
    return stamp_to_ns(stamp)


def ns_to_stamp(stamp_ns: int) -> Time:
    if stamp_ns < 0:
        raise MessageError(f'stamp: negative time {stamp_ns} ns')
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def header(stamp_ns: int, frame_id: str) -> Header:
    return Header(stamp=ns_to_stamp(stamp_ns), frame_id=frame_id)


def clock_msg(stamp_ns: int) -> Clock:
    return Clock(clock=ns_to_stamp(stamp_ns))


# --- validation helpers ----------------------------------------------------------------------

#: More joints than this in one joint_states is an oversized message, refused before it is
#: looked at any further (the arms have 3 to 5; a drive at most drive_protocol.MAX_JOINTS).
MAX_JOINTS = 64
#: Distortion vector lengths OpenCV understands (plumb_bob is 5; 0 = none given).
DISTORTION_LENGTHS = (0, 4, 5, 8, 12, 14)


def brief(items: Sequence[object] | str, limit: int = 8) -> str:
    """A bounded rendering of a list (or string) for an error text: an oversized message
    must not make an oversized log line."""
    if isinstance(items, str):
        return repr(items) if len(items) <= 4 * limit else repr(items[:4 * limit]) + '...'
    items = list(items)
    shown = ', '.join(repr(i) if isinstance(i, str) else str(i) for i in items[:limit])
    return f'[{shown}{f", ... ({len(items)} in all)" if len(items) > limit else ""}]'


def finite_array(field: str, values, shape: tuple[int | None, ...]) -> np.ndarray:
    """`values` as a float64 array of `shape` (None = any length), finite, else MessageError."""
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MessageError(f'{field}: not numeric ({exc})') from None
    if arr.ndim != len(shape) or any(n is not None and n != s for n, s in zip(shape, arr.shape)):
        want = 'x'.join('N' if n is None else str(n) for n in shape)
        got = 'x'.join(str(s) for s in arr.shape) or 'scalar'
        raise MessageError(f'{field}: expected shape {want}, got {got}')
    bad = ~np.isfinite(arr)
    if bad.any():
        raise MessageError(f'{field}: {int(bad.sum())} value(s) are NaN or inf '
                           f'(first at index {tuple(int(i) for i in np.argwhere(bad)[0])})')
    return arr


# --- joint states ----------------------------------------------------------------------------

def joint_state_to_msg(names: Sequence[str], position: np.ndarray, velocity: np.ndarray,
                       stamp_ns: int, effort: np.ndarray | None = None) -> JointState:
    """position, velocity, effort: shape (J,), rad, rad/s, N m."""
    n = len(names)
    msg = JointState(header=header(stamp_ns, ''), name=list(names))
    msg.position = finite_array('joint_states.position', position, (n,)).tolist()
    msg.velocity = finite_array('joint_states.velocity', velocity, (n,)).tolist()
    if effort is not None:
        msg.effort = finite_array('joint_states.effort', effort, (n,)).tolist()
    return msg


def joint_state_from_msg(msg: JointState, names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """(position, velocity), each shape (J,) in the order of `names`.

    Accepts the joints in any order; unknown or missing names raise. A message without
    velocities gives zeros for them (encoders that report angles only).
    """
    if len(msg.name) > MAX_JOINTS:
        raise MessageError(f'joint_states.name: {len(msg.name)} joints, at most {MAX_JOINTS}')
    got = list(msg.name)
    unknown = sorted(set(got) - set(names))
    if unknown:
        raise MessageError(f'joint_states.name: unknown joint(s) {brief(unknown)}; expected '
                           f'{list(names)}')
    missing = [n for n in names if n not in got]
    if missing:
        raise MessageError(f'joint_states.name: missing joint(s) {missing}')
    if len(set(got)) != len(got):
        raise MessageError(f'joint_states.name: duplicate joint names in {brief(got)}')
    position = finite_array('joint_states.position', msg.position, (len(got),))
    if len(msg.velocity) == 0:
        velocity = np.zeros(len(got))
    else:
        velocity = finite_array('joint_states.velocity', msg.velocity, (len(got),))
    order = [got.index(n) for n in names]
    return position[order], velocity[order]


# --- pressure, motor and joint commands -------------------------------------------------------

def pressures_to_msg(pressures_kpa: np.ndarray) -> Float64MultiArray:
    """pressures_kpa: shape (J, 2), gauge kPa, columns (agonist, antagonist)."""
    arr = finite_array('pressure_command.data', pressures_kpa, (None, 2))
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=PRESSURE_DIMS[0], size=arr.shape[0], stride=arr.size),
        MultiArrayDimension(label=PRESSURE_DIMS[1], size=2, stride=2),
    ]
    msg.data = arr.ravel().tolist()
    return msg


def pressures_from_msg(msg: Float64MultiArray, n_joints: int) -> np.ndarray:
    """`pressure_command` -> shape (n_joints, 2), gauge kPa, columns (agonist, antagonist).

    Accepted as ROS users send it (like ros2_control's forward_command_controller): plain
    `data` of length 2 * n_joints, row-major (j0 agonist, j0 antagonist, j1 agonist, ...),
    with an empty layout; or with our layout `joint` x `chamber` (labels may be empty, the
    sizes must match). A layout that contradicts, a wrong length or NaN/inf raise.
    """
    _check_layout('pressure_command', msg, PRESSURE_DIMS, (n_joints, 2))
    data = finite_array('pressure_command.data', msg.data, (n_joints * 2,))
    return data.reshape(n_joints, 2)


def motor_to_msg(motor: np.ndarray) -> Float64MultiArray:
    """motor: shape (m,), normalized to [0, 1] (paper eq. 3); out of range raises."""
    arr = finite_array('motor_command.data', motor, (None,))
    check_unit_interval('motor_command.data', arr)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=MOTOR_DIM, size=arr.size, stride=arr.size)]
    msg.data = arr.tolist()
    return msg


def answer_to_msg(motor: np.ndarray, stamp_ns: int) -> JointState:
    """`sofm_controller/answer`: the (m,) command in [0, 1] the map sent for the target frame
    stamped `stamp_ns` (`position`; no names, velocities or efforts)."""
    arr = finite_array('answer.position', motor, (None,))
    check_unit_interval('answer.position', arr)
    return JointState(header=header(stamp_ns, ''), position=arr.tolist())


def answer_from_msg(msg: JointState, n_motors: int) -> tuple[np.ndarray, int]:
    """`sofm_controller/answer` -> ((n_motors,) command in [0, 1], stamp of the target frame
    it answers, ns); a wrong length, NaN/inf, values outside [0, 1] or a bad stamp raise."""
    stamp = valid_stamp_ns(msg.header.stamp, 'answer.header.stamp')
    arr = finite_array('answer.position', msg.position, (n_motors,))
    check_unit_interval('answer.position', arr)
    return arr, stamp


def motor_from_msg(msg: Float64MultiArray, n_motors: int, field: str = 'motor_command') -> np.ndarray:
    """`motor_command` / `joint_command` -> shape (n_motors,), normalized motor units in [0, 1]
    (paper eq. 3: 0 = agonist fully relaxed, 1 = fully contracted), one per joint in the order
    of `joint_states.name`.

    Accepted as ROS users send it (like forward_command_controller): plain `data` of length
    n_motors with an empty layout, or with our layout (one dimension `motor`, or unlabeled, of
    size n_motors). A contradicting layout, a wrong length, NaN/inf or values outside [0, 1]
    raise.
    """
    _check_layout(field, msg, (MOTOR_DIM,), (n_motors,))
    arr = finite_array(f'{field}.data', msg.data, (n_motors,))
    check_unit_interval(f'{field}.data', arr)
    return arr


def _check_layout(field: str, msg: Float64MultiArray, labels: tuple[str, ...],
                  sizes: tuple[int, ...]) -> None:
    """MessageError unless `msg.layout` is empty or says `labels` x `sizes` (labels may be '')."""
    dims = msg.layout.dim
    want = [(label, size) for label, size in zip(labels, sizes)]
    if msg.layout.data_offset != 0:
        raise MessageError(f'{field}.layout.data_offset: {msg.layout.data_offset}, must be 0')
    if not dims:
        return  # plain data: the length alone is checked (by the caller)
    got = [(d.label, int(d.size)) for d in dims]
    if len(dims) != len(labels) or any(
            (label not in ('', want_label)) or size != want_size
            for (label, size), (want_label, want_size) in zip(got, want)):
        raise MessageError(f'{field}.layout.dim: {got} contradicts the expected {want} '
                           '(or send an empty layout with the data in that order)')


# --- the map's lattice on an image ------------------------------------------------------------

def lattice_to_msg(grid_px: np.ndarray) -> Float64MultiArray:
    """grid_px (*lattice, 2) px: every neuron's visual prototype in one camera (u, v)."""
    arr = finite_array('lattice.data', grid_px, (None,) * (np.ndim(grid_px) - 1) + (2,))
    if arr.ndim < 2:
        raise MessageError(f'lattice.data: shape {arr.shape}, expected (*lattice, 2)')
    msg = Float64MultiArray()
    strides = np.cumprod(arr.shape[::-1])[::-1]
    msg.layout.dim = [MultiArrayDimension(label=LATTICE_DIM if i < arr.ndim - 1 else PIXEL_DIM,
                                          size=int(n), stride=int(st))
                      for i, (n, st) in enumerate(zip(arr.shape, strides))]
    msg.data = arr.ravel().tolist()
    return msg


def lattice_from_msg(msg: Float64MultiArray) -> np.ndarray:
    """`camera/<cam>/lattice_px` -> (*lattice, 2) px."""
    dims = msg.layout.dim
    labels = [d.label for d in dims]
    if len(dims) < 2 or labels[-1] != PIXEL_DIM or any(x != LATTICE_DIM for x in labels[:-1]) \
            or dims[-1].size != 2:
        raise MessageError(f'lattice.layout.dim: {brief([(d.label, d.size) for d in dims])}, expected '
                           f"one or more '{LATTICE_DIM}' then ('{PIXEL_DIM}', 2)")
    shape = tuple(int(d.size) for d in dims)
    # math.prod: exact (numpy's int64 product of u32 sizes can wrap around to the data length)
    return finite_array('lattice.data', msg.data, (math.prod(shape),)).reshape(shape)


def check_unit_interval(field: str, arr: np.ndarray) -> None:
    out = (arr < 0.0) | (arr > 1.0)
    if out.any():
        i = int(np.flatnonzero(out)[0])
        raise MessageError(f'{field}[{i}] = {arr[i]:.6g} is outside the normalized range [0, 1]')


def motor_to_pressures(motor: np.ndarray, stiffness_kpa: float | np.ndarray,
                       max_kpa: float) -> np.ndarray:
    """Co-contraction mapping of a normalized motor vector to muscle pressures.

    motor: shape (J,) in [0, 1]; stiffness_kpa: the total pressure per joint (scalar or (J,)),
    which sets the joint's stiffness. Agonist gets stiffness * v, antagonist stiffness * (1-v).
    Returns shape (J, 2) kPa, (agonist, antagonist).
    """
    v = finite_array('motor', motor, (None,))
    check_unit_interval('motor', v)
    total = np.broadcast_to(np.asarray(stiffness_kpa, dtype=np.float64), v.shape)
    if (total <= 0).any() or (total > 2 * max_kpa).any():
        raise MessageError(f'stiffness_kpa: {total.tolist()} must be in (0, 2 * max_kpa = {2 * max_kpa}]')
    pressures = np.stack([total * v, total * (1.0 - v)], axis=1)
    return np.minimum(pressures, max_kpa)


def pressures_to_motor(pressures_kpa: np.ndarray) -> np.ndarray:
    """Inverse of `motor_to_pressures` below saturation: v = p_ago / (p_ago + p_ant)."""
    p = finite_array('pressures', pressures_kpa, (None, 2))
    total = p.sum(axis=1)
    return np.where(total > 0, p[:, 0] / np.where(total > 0, total, 1.0), 0.5)


# --- points and poses ------------------------------------------------------------------------

def point_to_msg(xyz: np.ndarray, stamp_ns: int, frame_id: str) -> PointStamped:
    """xyz: shape (3,) (world, m) or (2,) (pixel u, v; z is set to 0)."""
    arr = np.asarray(xyz, dtype=np.float64)
    if arr.shape == (2,):
        arr = np.append(arr, 0.0)
    arr = finite_array(f'point[{frame_id}]', arr, (3,))
    return PointStamped(header=header(stamp_ns, frame_id),
                        point=Point(x=float(arr[0]), y=float(arr[1]), z=float(arr[2])))


def point_from_msg(msg: PointStamped) -> tuple[np.ndarray, int]:
    """(xyz shape (3,), stamp_ns)."""
    p = msg.point
    return (finite_array(f'point[{brief(msg.header.frame_id)}]', [p.x, p.y, p.z], (3,)),
            valid_stamp_ns(msg.header.stamp))


def pixel_from_msg(msg: PointStamped) -> tuple[np.ndarray, int]:
    """(uv shape (2,), stamp_ns) from a `camera/<cam>/<object>_px` message."""
    xyz, stamp = point_from_msg(msg)
    return xyz[:2], stamp


def rotation_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """rot: shape (3, 3) rotation matrix -> (4,) quaternion (x, y, z, w), w >= 0."""
    r = finite_array('rotation', rot, (3, 3))
    if not np.allclose(r @ r.T, np.eye(3), atol=1e-6) or np.linalg.det(r) < 0:
        raise MessageError('rotation: not a proper rotation matrix')
    # Shepperd's method: divide by the largest of the four candidates for accuracy.
    tr = np.trace(r)
    i = int(np.argmax([r[0, 0], r[1, 1], r[2, 2], tr]))
    if i == 3:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = np.array([(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
                      (r[1, 0] - r[0, 1]) / s, s / 4])
    else:
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = np.empty(4)
        q[i] = s / 4
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
        q[3] = (r[k, j] - r[j, k]) / s
    if q[3] < 0:
        q = -q
    return q / np.linalg.norm(q)


def quaternion_to_rotation(q: np.ndarray) -> np.ndarray:
    """q: shape (4,) (x, y, z, w), any norm > 0 -> (3, 3)."""
    qq = finite_array('orientation', q, (4,))
    big = float(np.abs(qq).max())
    if big == 0.0:
        raise MessageError('orientation: zero quaternion')
    x, y, z, w = qq / big          # any scale: 1e300 or 1e-300 must neither overflow nor vanish
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n
    return np.array([
        [1 - s * (y * y + z * z), s * (x * y - z * w), s * (x * z + y * w)],
        [s * (x * y + z * w), 1 - s * (x * x + z * z), s * (y * z - x * w)],
        [s * (x * z - y * w), s * (y * z + x * w), 1 - s * (x * x + y * y)],
    ])


def pose_to_msg(position: np.ndarray, rotation: np.ndarray, stamp_ns: int,
                frame_id: str = 'world') -> PoseStamped:
    """A frame's pose in `frame_id`: position (3,) m, rotation (3, 3) (columns = its axes)."""
    p = finite_array('pose.position', position, (3,))
    q = rotation_to_quaternion(rotation)
    return PoseStamped(header=header(stamp_ns, frame_id), pose=Pose(
        position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
        orientation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))))


def pose_from_msg(msg: PoseStamped) -> tuple[np.ndarray, np.ndarray]:
    """(position (3,), rotation (3, 3))."""
    p, o = msg.pose.position, msg.pose.orientation
    return (finite_array('pose.position', [p.x, p.y, p.z], (3,)),
            quaternion_to_rotation(np.array([o.x, o.y, o.z, o.w])))


# --- images and calibration ------------------------------------------------------------------

def image_to_msg(rgb: np.ndarray, stamp_ns: int, frame_id: str) -> Image:
    """rgb: shape (H, W, 3) uint8 -> sensor_msgs/Image rgb8."""
    arr = np.asarray(rgb)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 3:
        raise MessageError(f'image: expected HxWx3 uint8, got {arr.shape} {arr.dtype}')
    h, w, _ = arr.shape
    msg = Image(header=header(stamp_ns, frame_id), height=h, width=w, encoding='rgb8',
                is_bigendian=0, step=3 * w)
    msg.data = np.ascontiguousarray(arr).tobytes()
    return msg


def image_from_msg(msg: Image) -> np.ndarray:
    """sensor_msgs/Image (rgb8 or bgr8) -> (H, W, 3) uint8 RGB, validated."""
    if msg.encoding not in ('rgb8', 'bgr8'):
        raise MessageError(f'image.encoding: {brief(msg.encoding)} is not supported (rgb8, bgr8)')
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    if h <= 0 or w <= 0:
        raise MessageError(f'image: empty ({w}x{h})')
    if step < 3 * w:
        raise MessageError(f'image.step: {step} < 3 * width ({3 * w})')
    data = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if data.size != step * h:
        raise MessageError(f'image.data: {data.size} bytes, expected step*height = {step * h}')
    arr = data.reshape(h, step)[:, :3 * w].reshape(h, w, 3)
    return arr[:, :, ::-1].copy() if msg.encoding == 'bgr8' else arr.copy()


def camera_info_to_msg(k: np.ndarray, width: int, height: int, stamp_ns: int, frame_id: str,
                       distortion: np.ndarray | None = None,
                       distortion_model: str = 'plumb_bob',
                       rectification: np.ndarray | None = None,
                       projection: np.ndarray | None = None) -> CameraInfo:
    """k: (3, 3) intrinsics; distortion: (N,) coefficients of `distortion_model` (None: zeros);
    rectification: (3, 3) (None: identity); projection: (3, 4) (None: [k | 0])."""
    kk = finite_array('camera_info.k', k, (3, 3))
    d = np.zeros(5) if distortion is None else finite_array('camera_info.d', distortion, (None,))
    if width <= 0 or height <= 0:
        raise MessageError(f'camera_info: size {width}x{height} must be positive')
    if projection is None:
        p = np.zeros((3, 4))
        p[:, :3] = kk
    else:
        p = finite_array('camera_info.p', projection, (3, 4))
    r = np.eye(3) if rectification is None else finite_array('camera_info.r', rectification, (3, 3))
    msg = CameraInfo(header=header(stamp_ns, frame_id), width=int(width), height=int(height),
                     distortion_model=distortion_model)
    msg.d = d.tolist()
    msg.k = kk.ravel()
    msg.r = r.ravel()
    msg.p = p.ravel()
    return msg


def camera_info_from_msg(msg: CameraInfo) -> tuple[np.ndarray, np.ndarray, int, int]:
    """(k (3, 3), distortion (N,), width, height), validated."""
    k = finite_array('camera_info.k', np.asarray(msg.k), (9,)).reshape(3, 3)
    if k[0, 0] <= 0 or k[1, 1] <= 0:
        raise MessageError(f'camera_info.k: focal lengths {k[0, 0]}, {k[1, 1]} must be positive '
                           '(an uncalibrated camera has k all zero)')
    if msg.width <= 0 or msg.height <= 0:
        raise MessageError(f'camera_info: size {msg.width}x{msg.height} must be positive')
    if len(msg.d) not in DISTORTION_LENGTHS:
        raise MessageError(f'camera_info.d: {len(msg.d)} coefficients, expected one of '
                           f'{list(DISTORTION_LENGTHS)}')
    d = finite_array('camera_info.d', np.asarray(msg.d, dtype=np.float64), (None,))
    return k, d, int(msg.width), int(msg.height)


# --- event reports (diagnostic_msgs/DiagnosticStatus) -----------------------------------------
# An event record (a frozen dataclass of int, float, bool and str fields with `validate` and
# `describe`) travels as one DiagnosticStatus: one KeyValue per field, in field order.

#: DiagnosticStatus.name of every practice report.
PRACTICE_STATUS = 'cerebellar_corrector/practice'
#: KeyValue keys, in this order: the fields of `PracticeEvent`.
PRACTICE_KEYS = tuple(f.name for f in dataclasses.fields(PracticeEvent))
#: DiagnosticStatus.name of every reach report.
REACH_STATUS = 'sofm_controller/reach'
#: DiagnosticStatus.name of every babbling step report.
BABBLE_STEP_STATUS = 'sofm_controller/babble_step'


def _event_to_status(event, status: str, failed: bool) -> DiagnosticStatus:
    """ints in decimal, floats as repr so they round-trip exactly, inf as 'inf', bools
    'true'/'false'; level WARN if `failed`, else OK; the message is `event.describe()`."""
    event.validate()
    values = []
    for f in dataclasses.fields(event):
        v = getattr(event, f.name)
        if isinstance(v, bool):
            text = 'true' if v else 'false'
        else:
            text = repr(v) if isinstance(v, float) else str(v)
        values.append(KeyValue(key=f.name, value=text))
    level = DiagnosticStatus.WARN if failed else DiagnosticStatus.OK
    return DiagnosticStatus(level=level, name=status, message=event.describe(), hardware_id='',
                            values=values)


def _event_from_status(msg: DiagnosticStatus, cls: type, status: str, what: str):
    """The `cls` record a status of `_event_to_status` carries, validated (MessageError names
    the key, as `<what>.<key>`)."""
    if msg.name != status:
        raise MessageError(f'{what}: status name {msg.name!r}, expected {status!r}')
    got: dict[str, str] = {}
    for kv in msg.values:
        if kv.key in got:
            raise MessageError(f'{what}.{kv.key}: given twice')
        got[kv.key] = kv.value
    spec = dataclasses.fields(cls)
    missing = [f.name for f in spec if f.name not in got]
    if missing:
        raise MessageError(f'{what}: missing key(s) {missing}')
    fields: dict[str, object] = {}
    for f in spec:
        text, kind = got[f.name], str(f.type)
        if kind == 'bool':
            if text not in ('true', 'false'):
                raise MessageError(f'{what}.{f.name}: {text!r} is not true or false')
            fields[f.name] = text == 'true'
        elif kind in ('int', 'float'):
            try:
                fields[f.name] = int(text) if kind == 'int' else float(text)
            except ValueError:
                noun = 'an integer' if kind == 'int' else 'a number'
                raise MessageError(f'{what}.{f.name}: {text!r} is not {noun}') from None
        else:
            fields[f.name] = text
    return cls(**fields).validate()


def practice_to_msg(event: PracticeEvent) -> DiagnosticStatus:
    """A practice report; level WARN for a failed outcome."""
    return _event_to_status(event, PRACTICE_STATUS, event.kind == 'outcome' and not event.reached)


def practice_from_msg(msg: DiagnosticStatus) -> PracticeEvent:
    """The event a `practice_to_msg` status carries, validated (MessageError names the key)."""
    return _event_from_status(msg, PracticeEvent, PRACTICE_STATUS, 'practice')


def reach_to_msg(event: ReachEvent) -> DiagnosticStatus:
    """A reach report; level WARN when the hand was not seen at the end."""
    return _event_to_status(event, REACH_STATUS, not math.isfinite(event.error))


def reach_from_msg(msg: DiagnosticStatus) -> ReachEvent:
    """The event a `reach_to_msg` status carries, validated (MessageError names the key)."""
    return _event_from_status(msg, ReachEvent, REACH_STATUS, 'reach')


def babble_step_to_msg(event: BabbleStepEvent) -> DiagnosticStatus:
    """A babbling step report; level WARN when the step was skipped."""
    return _event_to_status(event, BABBLE_STEP_STATUS, not event.learned)


def babble_step_from_msg(msg: DiagnosticStatus) -> BabbleStepEvent:
    """The event a `babble_step_to_msg` status carries, validated (MessageError names the
    key)."""
    return _event_from_status(msg, BabbleStepEvent, BABBLE_STEP_STATUS, 'babble_step')
