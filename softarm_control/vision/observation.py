"""The visual observation r of a marker: normalized pixel coordinates over all cameras.

r = [u_1 / W_1, v_1 / H_1, u_2 / W_2, v_2 / H_2, ...] in camera order (`arm.camera_names`):
2-D for the planar arm's one camera, 4-D for a stereo pair (paper eq. 1). Pixels are the
contract's (u right, v down, pixel index coordinates).

`Observer` is what babbling and reaching need; `ProjectedObserver` projects the simulator's
ground-truth marker positions through the exact `CameraModel` and adds Gaussian pixel noise
(fast, no rendering). `softarm_control.vision.rendered_observer.RenderedObserver` (the detector's)
renders frames and runs the detector instead; `softarm_control.vision.observers.make_observer`
picks one by name.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from softarm_core.arm_api import Arm

VISION_MODES: tuple[str, ...] = ('projected', 'rendered')


class Observer(Protocol):
    def observe(self, arm: Arm, obj: str) -> np.ndarray | None:
        """r of `obj` ('hand', 'wrist', 'target'), shape (2 * n_cameras,), or None if it is
        not visible in some camera."""


def normalize_pixels(uv: np.ndarray, sizes: Sequence[tuple[int, int]]) -> np.ndarray:
    """uv (n_cameras, 2) pixels, sizes [(width, height)] per camera -> r (2 * n_cameras,)."""
    uv = np.asarray(uv, dtype=np.float64).reshape(len(sizes), 2)
    return (uv / np.asarray(sizes, dtype=np.float64)).ravel()


def denormalize_pixels(r: np.ndarray, sizes: Sequence[tuple[int, int]]) -> np.ndarray:
    """Inverse of `normalize_pixels`: (n_cameras, 2) pixels."""
    sizes_arr = np.asarray(sizes, dtype=np.float64)
    return np.asarray(r, dtype=np.float64).reshape(len(sizes), 2) * sizes_arr


def visual_dims(arm: Arm) -> int:
    """Length of r for `arm`."""
    return 2 * len(arm.camera_names)


class ProjectedObserver:
    """Exact projection of ground-truth markers plus N(0, pixel_noise_px^2) per coordinate.

    Visibility is decided on the noise-free projection (in front and inside the image), the
    same rule as `CameraModel.visible`.
    """

    def __init__(self, pixel_noise_px: float = 0.5, seed: int | None = 0) -> None:
        if not pixel_noise_px >= 0.0:
            raise ValueError(f'pixel_noise_px: {pixel_noise_px} must be >= 0')
        self.pixel_noise_px = float(pixel_noise_px)
        self._rng = np.random.default_rng(seed)

    def observe(self, arm: Arm, obj: str) -> np.ndarray | None:
        position = arm.marker_positions()[obj][None, :]
        uvs, sizes = [], []
        for name in arm.camera_names:
            cam = arm.camera(name)
            uv, in_front = cam.project(position)
            if not cam.visible(uv, in_front)[0]:
                return None
            uvs.append(uv[0])
            sizes.append((cam.width, cam.height))
        uv = np.array(uvs)
        if self.pixel_noise_px > 0.0:
            uv = uv + self._rng.normal(0.0, self.pixel_noise_px, uv.shape)
        return normalize_pixels(uv, sizes)
