"""Visual observation r: exact projection, normalization, noise, visibility, vision modes."""

from __future__ import annotations

import numpy as np
import pytest

from softarm_control.vision.observation import (
    ProjectedObserver,
    denormalize_pixels,
    normalize_pixels,
    visual_dims,
)
from softarm_control.vision.observers import make_observer
from softarm_control.vision.rendered_observer import RenderedObserver
from softarm_sim.arms import make_arm


@pytest.fixture(scope='module')
def planar():
    return make_arm('planar')


def test_r_is_the_normalized_projection_of_ground_truth(planar):
    planar.apply_motor(np.array([0.3, 0.6, 0.5]))
    planar.settle()
    r = ProjectedObserver(pixel_noise_px=0.0).observe(planar, 'hand')
    cam = planar.camera('overhead')
    uv, _ = cam.project(planar.marker_positions()['hand'][None])
    assert r.shape == (visual_dims(planar),) == (2,)
    np.testing.assert_allclose(r, uv[0] / [cam.width, cam.height])
    np.testing.assert_allclose(denormalize_pixels(r, [(cam.width, cam.height)])[0], uv[0])


def test_pixel_noise_has_the_configured_std(planar):
    obs = ProjectedObserver(pixel_noise_px=2.0, seed=4)
    exact = ProjectedObserver(pixel_noise_px=0.0).observe(planar, 'hand')
    cam = planar.camera('overhead')
    px = np.array([(obs.observe(planar, 'hand') - exact) * [cam.width, cam.height]
                   for _ in range(2000)])
    assert np.all(np.abs(px.mean(0)) < 0.15)
    np.testing.assert_allclose(px.std(0), 2.0, rtol=0.08)


def test_invisible_marker_gives_none(planar):
    planar.place_target(np.array([5.0, 5.0, 0.1]))  # far outside the overhead view
    assert ProjectedObserver().observe(planar, 'target') is None
    planar.place_target(planar.marker_positions()['hand'])
    assert ProjectedObserver().observe(planar, 'target') is not None


def test_normalize_stacks_cameras():
    r = normalize_pixels(np.array([[320, 240], [64, 48]]), [(640, 480), (128, 96)])
    np.testing.assert_allclose(r, [0.5, 0.5, 0.5, 0.5])


def test_vision_modes():
    assert isinstance(make_observer('projected', pixel_noise_px=0.0), ProjectedObserver)
    with pytest.raises(ValueError, match='unknown vision mode'):
        make_observer('psychic')
    with pytest.raises(ValueError, match='pixel_noise_px'):
        ProjectedObserver(pixel_noise_px=-1)
    assert isinstance(make_observer('rendered'), RenderedObserver)
