"""Triangulation against known geometry: exact, noisy, distorted, and the degenerate cases."""

from __future__ import annotations

import numpy as np
import pytest

from softarm_control.vision.stereo import CalibratedCamera, triangulate

K = np.array([[580.0, 0.0, 319.5], [0.0, 580.0, 239.5], [0.0, 0.0, 1.0]])


def look_at(position, target=(0.0, 0.0, 0.3), up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Rotation whose columns are the optical x (right), y (down), z (forward) axes."""
    z = np.asarray(target, float) - np.asarray(position, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


def rig(distortion=None) -> list[CalibratedCamera]:
    positions = [np.array([-0.6, -1.5, 1.0]), np.array([0.6, -1.5, 1.0])]
    return [CalibratedCamera(K, p, look_at(p), distortion) for p in positions]


def test_exact_pixels_give_the_point_and_zero_reprojection():
    rng = np.random.default_rng(0)
    cams = rig()
    for p in rng.uniform([-0.4, -0.4, 0.0], [0.4, 0.4, 0.8], (50, 3)):
        tri = triangulate(cams, [c.project(p) for c in cams])
        assert np.linalg.norm(tri.point - p) < 1e-7
        assert tri.rms_px < 1e-6 and tri.n_cameras == 2


def test_pixel_noise_gives_mm_error_and_its_reprojection():
    rng = np.random.default_rng(1)
    cams = rig()
    errs, rms = [], []
    for p in rng.uniform([-0.4, -0.4, 0.0], [0.4, 0.4, 0.8], (200, 3)):
        px = [c.project(p) + rng.normal(0, 0.2, 2) for c in cams]
        tri = triangulate(cams, px)
        errs.append(np.linalg.norm(tri.point - p))
        rms.append(tri.rms_px)
    # 0.2 px at f = 580 and ~1.8 m is ~0.6 mm laterally, more in depth (baseline 1.2 m).
    assert np.median(errs) < 2e-3
    assert 0.02 < np.median(rms) < 0.3


def test_refinement_minimizes_reprojection_error():
    rng = np.random.default_rng(2)
    cams = rig() + [CalibratedCamera(K, np.array([0.0, 1.6, 1.4]), look_at([0.0, 1.6, 1.4]))]
    p = np.array([0.1, -0.2, 0.4])
    px = [c.project(p) + rng.normal(0, 2.0, 2) for c in cams]
    refined = triangulate(cams, px, refine_iterations=10)
    linear = triangulate(cams, px, refine_iterations=0)
    assert refined.n_cameras == 3
    assert np.sum(refined.reprojection_px ** 2) <= np.sum(linear.reprojection_px ** 2) + 1e-12


def test_distorted_cameras_are_undistorted():
    d = np.array([-0.2, 0.05, 0.001, -0.001, 0.0])
    cams = rig(d)
    p = np.array([0.7, -0.3, 0.8])  # near the image corners, where distortion is large
    px = [c.project(p) for c in cams]
    assert np.linalg.norm(px[0] - rig()[0].project(p)) > 10.0
    tri = triangulate(cams, px)
    assert np.linalg.norm(tri.point - p) < 1e-5


def test_one_camera_has_no_world_position():
    cams = rig()
    p = np.array([0.0, 0.0, 0.3])
    assert triangulate(cams[:1], [cams[0].project(p)]) is None
    assert triangulate([], []) is None


def test_degenerate_and_mismatched_inputs():
    cams = rig()
    same = [cams[0], cams[0]]  # no baseline: the rays coincide
    px = cams[0].project(np.array([0.1, 0.1, 0.3]))
    assert triangulate(same, [px, px]) is None
    with pytest.raises(ValueError, match='2 cameras but 1'):
        triangulate(cams, [px])
    # A point behind the cameras (rays meeting behind them) has no valid world position.
    behind = np.array([0.0, -3.0, 1.0])
    cam_px = [(c.k @ (c.rotation.T @ (behind - c.position)))[:2] /
              (c.rotation.T @ (behind - c.position))[2] for c in cams]
    assert triangulate(cams, cam_px) is None
