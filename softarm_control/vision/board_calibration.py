"""Camera calibration from images of a printed chessboard (pure: OpenCV and numpy).

- Intrinsics: `calibrate_intrinsics` finds the board's inner corners in each view
  (`find_corners`: OpenCV's sector-based detector, orientation fixed by the board's colour
  pattern, `softarm_core.board`) and runs `cv2.calibrateCamera` (plumb_bob, 5 coefficients).
- Extrinsics: the board lies at poses in the arm's frame (`world`) the user measured
  (a jig, marks on the table); `camera_pose` maps the corners of every placement to world
  and solves the camera's pose from all of them at once (`cv2.solvePnP`, refined by
  Levenberg-Marquardt): the optical frame's pose in world, `Extrinsics`.

The results are what `softarm_control.vision.calibration` loads (ROS camera_calibration YAML
and this package's extrinsics YAML); `extrinsics_to_yaml` writes the latter.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import yaml

from softarm_control.vision.calibration import CameraCalibration, Extrinsics
from softarm_core.board import Board
from softarm_msgs.names import WORLD_FRAME

MIN_VIEWS = 5   # fewer views leave the principal point and the distortion poorly fixed


class BoardCalibrationError(ValueError):
    """Too few usable views, or the board not found where it must be; the text says which."""


@dataclass(frozen=True)
class IntrinsicsResult:
    calibration: CameraCalibration
    rms_px: float          # RMS reprojection error over all corners of all used views
    views_used: int
    views_rejected: tuple[int, ...]   # indices where the board was not found


def _gray(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    raise BoardCalibrationError(f'image of shape {image.shape}: expected (H, W) or (H, W, 3)')


def _mean_level(gray: np.ndarray, p: np.ndarray, r: int) -> float | None:
    u, v = int(round(p[0])), int(round(p[1]))
    h, w = gray.shape
    if not (r <= u < w - r and r <= v < h - r):
        return None
    return float(gray[v - r:v + r + 1, u - r:u + r + 1].mean())


def find_corners(image: np.ndarray, board: Board) -> np.ndarray | None:
    """(cols * rows, 2) inner corners, px, in the order of `board.object_points()`, or None.

    OpenCV may return the corners starting from either end; the square beyond corner 0 is
    the black one, so the order is reversed when it is the brighter of the two."""
    gray = _gray(image)
    ok, corners = cv2.findChessboardCornersSB(gray, (board.cols, board.rows),
                                              cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY)
    if not ok:
        return None
    c = corners.reshape(-1, 2).astype(np.float64)
    grid = c.reshape(board.rows, board.cols, 2)

    def beyond(corner: np.ndarray, along_x: np.ndarray, along_y: np.ndarray) -> np.ndarray:
        return corner + 0.5 * ((corner - along_x) + (corner - along_y))   # diagonal square centre

    first = beyond(grid[0, 0], grid[0, 1], grid[1, 0])
    last = beyond(grid[-1, -1], grid[-1, -2], grid[-2, -1])
    r = max(1, int(0.15 * np.linalg.norm(grid[0, 1] - grid[0, 0])))
    a, b = _mean_level(gray, first, r), _mean_level(gray, last, r)
    if a is None or b is None:
        return None   # the outer squares are out of the image: orientation unknown
    return c[::-1].copy() if a > b else c


def calibrate_intrinsics(images: Sequence[np.ndarray], board: Board,
                         camera_name: str = '') -> IntrinsicsResult:
    """Intrinsics (plumb_bob) from views of the board; BoardCalibrationError if < MIN_VIEWS."""
    board.validate()
    if not images:
        raise BoardCalibrationError('no images')
    h, w = images[0].shape[:2]
    obj, img, rejected = [], [], []
    for i, image in enumerate(images):
        if image.shape[:2] != (h, w):
            raise BoardCalibrationError(f'image {i} is {image.shape[1]}x{image.shape[0]}, '
                                        f'the first {w}x{h}: one camera, one size')
        corners = find_corners(image, board)
        if corners is None:
            rejected.append(i)
            continue
        obj.append(board.object_points().astype(np.float32))
        img.append(corners.astype(np.float32))
    if len(obj) < MIN_VIEWS:
        raise BoardCalibrationError(f'the board ({board.cols}x{board.rows} inner corners) was '
                                    f'found in {len(obj)} of {len(images)} images; at least '
                                    f'{MIN_VIEWS} needed')
    # k3 fixed at 0: with a moderate lens it only fits noise (and bends the image edges)
    rms, k, dist, _, _ = cv2.calibrateCamera(obj, img, (w, h), None, None,
                                             flags=cv2.CALIB_FIX_K3)
    d = np.asarray(dist, dtype=np.float64).ravel()[:5]
    k = np.asarray(k, dtype=np.float64)
    cal = CameraCalibration(camera_name, w, h, k, 'plumb_bob', d, np.eye(3),
                            np.hstack([k, np.zeros((3, 1))]))
    return IntrinsicsResult(cal, float(rms), len(obj), tuple(rejected))


def camera_pose(views: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray]], board: Board,
                cal: CameraCalibration, camera_name: str = '') -> tuple[Extrinsics, float]:
    """The optical frame in world, and the RMS reprojection error (px), from images of the
    board at known world poses: views of (image, rotation (3, 3) columns = board axes in
    world, position (3,) = board origin in world, m).

    All corners of all views are world points of one solvePnP, so several placements spread
    over the workspace fix the camera's rotation better than one board would."""
    if not views:
        raise BoardCalibrationError('no reference image of the board at a known pose')
    world, pixels = [], []
    for i, (image, rotation, position) in enumerate(views):
        corners = find_corners(image, board)
        if corners is None:
            raise BoardCalibrationError(f'the board ({board.cols}x{board.rows} inner corners) '
                                        f'is not found in reference image {i}')
        world.append(board.object_points() @ np.asarray(rotation, dtype=np.float64).T
                     + np.asarray(position, dtype=np.float64))
        pixels.append(corners)
    obj, img = np.concatenate(world), np.concatenate(pixels)
    ok, rvec, tvec = cv2.solvePnP(obj, img, cal.k, cal.distortion, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        raise BoardCalibrationError('solvePnP found no camera pose for the reference images')
    rvec, tvec = cv2.solvePnPRefineLM(obj, img, cal.k, cal.distortion, rvec, tvec)
    proj, _ = cv2.projectPoints(obj, rvec, tvec, cal.k, cal.distortion)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, axis=1))))
    r_cw = cv2.Rodrigues(rvec)[0]           # world -> camera; the camera in world is its inverse
    return Extrinsics(-r_cw.T @ tvec.ravel(), r_cw.T, camera_name), rms


def extrinsics_to_yaml(ext: Extrinsics, comment: str = '') -> str:
    """The extrinsics YAML text (`softarm_control.vision.calibration.parse_extrinsics`)."""
    text = yaml.safe_dump({
        'frame_id': WORLD_FRAME, 'camera_name': ext.camera_name,
        'position': [float(x) for x in ext.position],
        'rotation': {'rows': 3, 'cols': 3, 'data': [float(x) for x in ext.rotation.ravel()]},
    }, sort_keys=False)
    return ''.join(f'# {line}\n' for line in comment.splitlines()) + text
