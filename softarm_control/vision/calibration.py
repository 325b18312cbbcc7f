"""Camera calibration files (pure: YAML in, validated arrays out).

Intrinsics: the standard ROS `camera_calibration` YAML (what `cameracalibrator` writes and
`camera_info_manager` reads):

    image_width: 640
    image_height: 480
    camera_name: left
    camera_matrix: {rows: 3, cols: 3, data: [fx, 0, cx, 0, fy, cy, 0, 0, 1]}
    distortion_model: plumb_bob
    distortion_coefficients: {rows: 1, cols: 5, data: [k1, k2, p1, p2, k3]}
    rectification_matrix: {rows: 3, cols: 3, data: [...]}
    projection_matrix: {rows: 3, cols: 4, data: [...]}

Extrinsics (this package's format; tf2 is not among the wheels): the pose of the camera's
optical frame (x right, y down, z forward) in `world`, as `camera/<cam>/pose` carries it:

    frame_id: world                 # optional; only `world` is accepted
    camera_name: left               # optional; checked against the camera if given
    position: [x, y, z]             # optical centre in world, m
    rotation: {rows: 3, cols: 3, data: [...]}   # columns = optical axes in world
    # or, instead of rotation:  orientation: [qx, qy, qz, qw]
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from softarm_msgs.convert import quaternion_to_rotation, rotation_to_quaternion
from softarm_msgs.errors import MessageError
from softarm_msgs.names import WORLD_FRAME

#: distortion models and their coefficient counts that OpenCV's pinhole functions accept.
DISTORTION_MODELS = {'plumb_bob': (4, 5), 'rational_polynomial': (8,)}


class CalibrationError(ValueError):
    """A calibration file is missing, malformed or inconsistent; the text names file and key."""


@dataclass(frozen=True)
class CameraCalibration:
    camera_name: str
    width: int
    height: int
    k: np.ndarray            # (3, 3)
    distortion_model: str
    distortion: np.ndarray   # (N,)
    rectification: np.ndarray  # (3, 3)
    projection: np.ndarray   # (3, 4)


@dataclass(frozen=True)
class Extrinsics:
    position: np.ndarray     # (3,) m
    rotation: np.ndarray     # (3, 3) columns = optical axes in world
    camera_name: str = ''


def _read_yaml(path: str | Path) -> tuple[dict[str, Any], str]:
    path = Path(path)
    try:
        tree = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise CalibrationError(f'{path}: no such calibration file') from None
    except (OSError, yaml.YAMLError) as exc:
        raise CalibrationError(f'{path}: cannot read it as YAML ({exc})') from None
    if not isinstance(tree, dict):
        raise CalibrationError(f'{path}: expected a mapping of calibration keys')
    return tree, str(path)


def _require(tree: dict, key: str, where: str) -> Any:
    if key not in tree:
        raise CalibrationError(f'{where}: missing key {key!r}')
    return tree[key]


def _matrix(tree: dict, key: str, shape: tuple[int, int] | None, where: str) -> np.ndarray:
    """A `{rows, cols, data}` entry as a finite (rows, cols) array; `shape` None = any."""
    m = _require(tree, key, where)
    if not isinstance(m, dict) or not {'rows', 'cols', 'data'} <= set(m):
        raise CalibrationError(f'{where}: {key} must be a mapping with rows, cols and data')
    rows, cols, data = m['rows'], m['cols'], m['data']
    if not (isinstance(rows, int) and isinstance(cols, int) and rows > 0 and cols > 0):
        raise CalibrationError(f'{where}: {key}.rows/cols must be positive integers, got {rows}, {cols}')
    if shape is not None and (rows, cols) != shape:
        raise CalibrationError(f'{where}: {key} is {rows}x{cols}, expected {shape[0]}x{shape[1]}')
    try:
        arr = np.asarray(data, dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationError(f'{where}: {key}.data is not a list of numbers') from None
    if arr.ndim != 1 or arr.size != rows * cols:
        raise CalibrationError(f'{where}: {key}.data has {arr.size} values, expected rows*cols = {rows * cols}')
    if not np.isfinite(arr).all():
        raise CalibrationError(f'{where}: {key}.data has NaN or inf')
    return arr.reshape(rows, cols)


def parse_calibration(tree: dict, where: str = 'calibration') -> CameraCalibration:
    """A ROS camera_calibration mapping -> CameraCalibration, validated."""
    width, height = _require(tree, 'image_width', where), _require(tree, 'image_height', where)
    if not (isinstance(width, int) and isinstance(height, int) and width > 0 and height > 0):
        raise CalibrationError(f'{where}: image_width/image_height must be positive integers, '
                               f'got {width!r}, {height!r}')
    k = _matrix(tree, 'camera_matrix', (3, 3), where)
    if k[0, 0] <= 0 or k[1, 1] <= 0 or k[2, 2] != 1.0 or k[1, 0] or k[2, 0] or k[2, 1]:
        raise CalibrationError(f'{where}: camera_matrix is not a pinhole K '
                               '[[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0')
    model = tree.get('distortion_model', 'plumb_bob')
    if model not in DISTORTION_MODELS:
        raise CalibrationError(f'{where}: distortion_model {model!r} is not supported '
                               f'({sorted(DISTORTION_MODELS)})')
    d = _matrix(tree, 'distortion_coefficients', None, where).ravel()
    if d.size not in DISTORTION_MODELS[model]:
        raise CalibrationError(f'{where}: {model} takes {DISTORTION_MODELS[model]} '
                               f'distortion coefficients, got {d.size}')
    r = _matrix(tree, 'rectification_matrix', (3, 3), where) if 'rectification_matrix' in tree else np.eye(3)
    if 'projection_matrix' in tree:
        p = _matrix(tree, 'projection_matrix', (3, 4), where)
    else:
        p = np.hstack([k, np.zeros((3, 1))])
    name = tree.get('camera_name', '')
    return CameraCalibration(str(name), width, height, k, model, d, r, p)


def load_calibration(path: str | Path) -> CameraCalibration:
    tree, where = _read_yaml(path)
    return parse_calibration(tree, where)


def parse_extrinsics(tree: dict, where: str = 'extrinsics') -> Extrinsics:
    frame = tree.get('frame_id', WORLD_FRAME)
    if frame != WORLD_FRAME:
        raise CalibrationError(f'{where}: frame_id {frame!r}: the pose must be in {WORLD_FRAME!r}')
    raw = _require(tree, 'position', where)
    try:
        position = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationError(f'{where}: position must be [x, y, z]') from None
    if position.shape != (3,) or not np.isfinite(position).all():
        raise CalibrationError(f'{where}: position must be 3 finite numbers [x, y, z] (m)')
    if ('rotation' in tree) == ('orientation' in tree):
        raise CalibrationError(f'{where}: give exactly one of rotation (3x3) or orientation (quaternion)')
    try:
        if 'rotation' in tree:
            rotation = _matrix(tree, 'rotation', (3, 3), where)
            rotation_to_quaternion(rotation)            # validates: proper rotation
        else:
            q = np.asarray(tree['orientation'], dtype=np.float64)
            if q.shape != (4,):
                raise CalibrationError(f'{where}: orientation must be [qx, qy, qz, qw]')
            rotation = quaternion_to_rotation(q)
    except MessageError as exc:
        raise CalibrationError(f'{where}: {exc}') from None
    except (TypeError, ValueError) as exc:
        if isinstance(exc, CalibrationError):
            raise
        raise CalibrationError(f'{where}: orientation must be 4 numbers [qx, qy, qz, qw]') from None
    return Extrinsics(position, rotation, str(tree.get('camera_name', '')))


def load_extrinsics(path: str | Path) -> Extrinsics:
    tree, where = _read_yaml(path)
    return parse_extrinsics(tree, where)


def calibration_to_yaml(cal: CameraCalibration) -> str:
    """The ROS camera_calibration YAML text of `cal` (round trip of `parse_calibration`)."""
    def mat(a: np.ndarray) -> dict:
        a = np.atleast_2d(a)
        return {'rows': a.shape[0], 'cols': a.shape[1], 'data': [float(x) for x in a.ravel()]}
    return yaml.safe_dump({
        'image_width': cal.width, 'image_height': cal.height, 'camera_name': cal.camera_name,
        'camera_matrix': mat(cal.k), 'distortion_model': cal.distortion_model,
        'distortion_coefficients': mat(cal.distortion[None, :]),
        'rectification_matrix': mat(cal.rectification), 'projection_matrix': mat(cal.projection),
    }, sort_keys=False)
