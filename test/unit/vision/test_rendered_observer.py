"""The detector on frames rendered by the simulator, against the exact camera projection.

Poses across each arm's workspace (random motor commands, settled); every camera at its
configured 640x480. Ground truth is `arm.camera(name).project` of the simulator's marker
positions; the detector sees only the pixels.
"""

from __future__ import annotations

import numpy as np
import pytest

from softarm_control.vision.observation import ProjectedObserver
from softarm_control.vision.rendered_observer import RenderedObserver
from softarm_control.vision.stereo import CalibratedCamera, triangulate
from softarm_msgs.names import OBJECTS
from softarm_sim.arms import make_arm

POSES = 25


@pytest.fixture(scope='module', params=['planar', 'limb3d', 'softarm'])
def rendered(request):
    """(arm, [(markers, cameras, detections per camera)] over POSES poses)."""
    arm = make_arm(request.param)
    observer = RenderedObserver()
    rng = np.random.default_rng(11)
    samples = []
    for _ in range(POSES):
        arm.apply_motor(rng.uniform(0.0, 1.0, arm.n_motors))
        arm.settle()
        cams = [arm.camera(n) for n in arm.camera_names]
        samples.append((arm.marker_positions(), cams, observer.detections(arm)))
    yield arm, samples
    arm.close()


def test_rendered_frames_are_640x480(rendered):
    arm, _ = rendered
    for name in arm.camera_names:
        assert arm.render(name).shape == (480, 640, 3)


def test_centroid_error_against_the_exact_projection(rendered):
    arm, samples = rendered
    errors, missed = [], 0
    for markers, cams, dets in samples:
        for obj in OBJECTS:
            for cam, d in zip(cams, dets[obj]):
                uv, front = cam.project(markers[obj][None])
                if not cam.visible(uv, front)[0]:
                    assert d is None, f'{obj} outside the image of {cam.name} but detected'
                    continue
                if d is None:
                    missed += 1          # occluded by the arm (checked separately below)
                    continue
                errors.append(np.linalg.norm(d.uv - uv[0]))
    errors = np.array(errors)
    n_views = len(samples) * len(OBJECTS) * len(arm.camera_names)
    print(f'{arm.name}: {len(errors)} detections, {missed} not visible, median '
          f'{np.median(errors):.3f} px, p95 {np.percentile(errors, 95):.3f} px, max {errors.max():.3f}')
    assert missed <= 0.1 * n_views, f'{missed} of {n_views} views lost'
    assert np.median(errors) <= 0.3
    assert np.percentile(errors, 95) <= 1.0


def test_triangulated_world_error(rendered):
    arm, samples = rendered
    if len(arm.camera_names) < 2:
        # One camera: a pixel is a ray, not a point; there is no world position.
        for _, cams, dets in samples:
            d = dets['hand'][0]
            assert d is not None and triangulate([CalibratedCamera.of(cams[0])], [d.uv]) is None
        return
    errors = []
    for markers, cams, dets in samples:
        for obj in OBJECTS:
            seen = [(CalibratedCamera.of(c), d.uv) for c, d in zip(cams, dets[obj]) if d is not None]
            if len(seen) < 2:
                continue
            tri = triangulate([s[0] for s in seen], [s[1] for s in seen])
            errors.append(np.linalg.norm(tri.point - markers[obj]))
    errors = np.array(errors) * 1e3
    print(f'{arm.name}: world error median {np.median(errors):.2f} mm, p95 {np.percentile(errors, 95):.2f} mm')
    assert len(errors) >= len(samples) * len(OBJECTS) * 0.8
    assert np.median(errors) <= 2.0


def test_observe_matches_the_projected_observer(rendered):
    arm, _ = rendered
    rendered_r = RenderedObserver().observe(arm, 'hand')
    exact_r = ProjectedObserver(pixel_noise_px=0.0).observe(arm, 'hand')
    assert rendered_r is not None and rendered_r.shape == (2 * len(arm.camera_names),)
    sizes = [(arm.camera(n).width, arm.camera(n).height) for n in arm.camera_names]
    px = (rendered_r - exact_r).reshape(-1, 2) * np.asarray(sizes)
    assert np.all(np.linalg.norm(px, axis=1) < 1.0)


def test_one_render_per_camera_serves_every_object_of_a_scene(rendered):
    arm, _ = rendered
    observer = RenderedObserver()
    for obj in OBJECTS:
        observer.observe(arm, obj)
    assert observer.frames_rendered == len(arm.camera_names)
    arm.place_target(arm.marker_positions()['target'] + np.array([0.01, 0.0, 0.0]))
    observer.observe(arm, 'target')       # the scene changed: rendered again
    assert observer.frames_rendered == 2 * len(arm.camera_names)


def test_occluded_and_out_of_view_targets_are_not_visible(rendered):
    arm, _ = rendered
    observer = RenderedObserver()
    home = arm.marker_positions()['target']
    try:
        arm.place_target(np.array([home[0], home[1], -0.3]))   # under the floor: hidden
        assert observer.observe(arm, 'target') is None
        arm.place_target(home + np.array([25.0, 0.0, 0.0]))     # far outside every image
        assert observer.observe(arm, 'target') is None
    finally:
        arm.place_target(home)
