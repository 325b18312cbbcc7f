"""Triangulation of one point seen by two or more calibrated cameras (pure numpy/OpenCV).

A camera is its intrinsics K (from CameraInfo), distortion, and the pose of its optical frame
in `world` (position t, rotation R with columns = optical axes), the convention of
`softarm_core.arm_api.CameraModel`: pixel ~ K @ R.T @ (p - t). The world point is the linear
DLT solution (normalized image coordinates, SVD), refined by a few Gauss-Newton steps on the
pixel reprojection error. One camera alone gives no world position (None).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class CalibratedCamera:
    """Intrinsics and extrinsics of one camera."""

    k: np.ndarray          # (3, 3)
    position: np.ndarray   # (3,) optical centre in world, m
    rotation: np.ndarray   # (3, 3) columns = optical x, y, z axes in world
    distortion: np.ndarray | None = None  # plumb_bob (k1, k2, p1, p2[, k3...]) or None

    @staticmethod
    def of(camera) -> CalibratedCamera:
        """From a `softarm_core.arm_api.CameraModel` (anything with k, position, rotation)."""
        return CalibratedCamera(np.asarray(camera.k, dtype=np.float64),
                                np.asarray(camera.position, dtype=np.float64),
                                np.asarray(camera.rotation, dtype=np.float64))

    def normalized(self, uv: np.ndarray) -> np.ndarray:
        """uv (2,) pixel -> (2,) undistorted normalized image coordinates (x/z, y/z)."""
        pt = np.asarray(uv, dtype=np.float64).reshape(1, 1, 2)
        if self.distortion is not None and np.any(self.distortion != 0):
            return cv2.undistortPoints(pt, self.k, self.distortion).reshape(2)
        kinv = np.linalg.inv(self.k)
        return (kinv @ np.array([pt[0, 0, 0], pt[0, 0, 1], 1.0]))[:2]

    def project(self, p: np.ndarray) -> np.ndarray | None:
        """p (3,) world -> (2,) pixel (with distortion), or None behind the camera."""
        cam = self.rotation.T @ (np.asarray(p, dtype=np.float64) - self.position)
        if cam[2] <= 1e-9:
            return None
        if self.distortion is not None and np.any(self.distortion != 0):
            uv, _ = cv2.projectPoints(cam.reshape(1, 1, 3), np.zeros(3), np.zeros(3), self.k, self.distortion)
            return uv.reshape(2)
        return (self.k @ (cam / cam[2]))[:2]


@dataclass(frozen=True)
class Triangulation:
    point: np.ndarray             # (3,) world, m
    reprojection_px: np.ndarray   # (N,) per camera, px
    n_cameras: int

    @property
    def rms_px(self) -> float:
        return float(np.sqrt(np.mean(self.reprojection_px ** 2)))


def triangulate(cameras: list[CalibratedCamera], pixels: list[np.ndarray],
                refine_iterations: int = 5) -> Triangulation | None:
    """The world point seen at pixels[i] (2,) by cameras[i]; None for fewer than 2 cameras
    or a degenerate geometry (rays parallel, point behind a camera)."""
    if len(cameras) != len(pixels):
        raise ValueError(f'{len(cameras)} cameras but {len(pixels)} pixel points')
    if len(cameras) < 2:
        return None
    # DLT on normalized coordinates: rows x * P3 - P1, y * P3 - P2 with P = [R.T | -R.T t].
    rows = []
    for cam, uv in zip(cameras, pixels):
        x, y = cam.normalized(uv)
        p = np.hstack([cam.rotation.T, (-cam.rotation.T @ cam.position)[:, None]])
        rows.append(x * p[2] - p[0])
        rows.append(y * p[2] - p[1])
    a = np.array(rows)
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    _, sv, vt = np.linalg.svd(a)
    if sv[-2] < 1e-9 * sv[0]:
        return None
    hom = vt[-1]
    if abs(hom[3]) < 1e-12:
        return None
    point = hom[:3] / hom[3]
    point = _refine(cameras, pixels, point, refine_iterations)
    errors = []
    for cam, uv in zip(cameras, pixels):
        proj = cam.project(point)
        if proj is None:
            return None
        errors.append(float(np.linalg.norm(proj - np.asarray(uv, dtype=np.float64))))
    return Triangulation(point, np.array(errors), len(cameras))


def _refine(cameras: list[CalibratedCamera], pixels: list[np.ndarray], point: np.ndarray,
            iterations: int) -> np.ndarray:
    """Gauss-Newton on the pixel reprojection error (numeric Jacobian, handles distortion)."""
    target = np.concatenate([np.asarray(uv, dtype=np.float64) for uv in pixels])

    def residual(p: np.ndarray) -> np.ndarray | None:
        proj = [cam.project(p) for cam in cameras]
        if any(q is None for q in proj):
            return None
        return np.concatenate(proj) - target

    r = residual(point)
    if r is None:
        return point
    eps = 1e-6
    for _ in range(iterations):
        jac = np.empty((r.size, 3))
        for j in range(3):
            dp = np.zeros(3)
            dp[j] = eps
            rj = residual(point + dp)
            if rj is None:
                return point
            jac[:, j] = (rj - r) / eps
        step, *_ = np.linalg.lstsq(jac, -r, rcond=None)
        candidate = point + step
        rc = residual(candidate)
        if rc is None or rc @ rc >= r @ r:
            break
        point, r = candidate, rc
        if np.linalg.norm(step) < 1e-9:
            break
    return point
