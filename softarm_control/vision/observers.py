"""The observer of a vision mode by name: what `softarm experiment --vision` and the bench pick.

`projected`: `observation.ProjectedObserver`, the idealized stand-in (true markers through the
camera model, Gaussian pixel noise); `rendered`: `rendered_observer.RenderedObserver`, MuJoCo
frames and the marker detector, as the graph sees the arm.
"""

from __future__ import annotations

from softarm_control.vision.observation import VISION_MODES, Observer, ProjectedObserver
from softarm_control.vision.rendered_observer import RenderedObserver

__all__ = ['make_observer']


def make_observer(mode: str, *, pixel_noise_px: float = 0.5, seed: int | None = 0) -> Observer:
    """'projected' -> ProjectedObserver (pixel_noise_px, seed); 'rendered' -> RenderedObserver."""
    if mode == 'projected':
        return ProjectedObserver(pixel_noise_px=pixel_noise_px, seed=seed)
    if mode == 'rendered':
        return RenderedObserver()
    raise ValueError(f'unknown vision mode {mode!r}; known: {list(VISION_MODES)}')
