"""Camera models against rendered frames: projection, optical frame, marker colours."""

import cv2
import numpy as np
import pytest

from softarm_core.arms import ARMS
from softarm_sim.arms import load_arm_config, make_arm
from softarm_sim.cameras import intrinsics

# The documented HSV ranges (OpenCV: H 0-179, S and V 0-255) of the marker colours.
HUES = {'target': 0, 'hand': 60, 'wrist': 120}


def marker_mask(rgb: np.ndarray, obj: str) -> np.ndarray:
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    h = hsv[..., 0].astype(int)
    dh = np.minimum(np.abs(h - HUES[obj]), 180 - np.abs(h - HUES[obj]))
    return (dh <= 10) & (hsv[..., 1] >= 150) & (hsv[..., 2] >= 100)


@pytest.fixture(scope='module', params=ARMS)
def arm(request):
    a = make_arm(request.param, load_arm_config(request.param))
    yield a
    a.close()


def test_intrinsics_from_fovy():
    k = intrinsics(90.0, 640, 480)
    assert k[0, 0] == pytest.approx(240.0) and k[1, 1] == pytest.approx(240.0)
    assert (k[0, 2], k[1, 2]) == (319.5, 239.5)


def test_optical_frame_is_a_rotation_looking_at_the_workspace(arm):
    arm.reset()
    for name in arm.camera_names:
        cam = arm.camera(name)
        r = cam.rotation
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
        assert np.linalg.det(r) == pytest.approx(1.0)
        hand = arm.marker_positions()['hand']
        assert (hand - cam.position) @ r[:, 2] > 0.5       # z forward: the hand is in front
        assert r[:, 1] @ np.array([0.0, 0.0, 1.0]) <= 1e-9  # y down: never pointing up


def test_markers_appear_where_the_camera_model_projects_them(arm):
    rng = np.random.default_rng(21)
    errors = []
    for _ in range(4):
        arm.reset()
        arm.apply_motor(rng.uniform(0.15, 0.85, arm.n_motors))
        arm.settle()
        markers = arm.marker_positions()
        # planar: targets lie in the plane of the arm; 3-D arms: anywhere above the floor
        offset = rng.uniform(-0.25, 0.25, 3) * [1, 1, 0 if arm.name == 'planar' else 0.5]
        arm.place_target(markers['hand'] + offset)
        markers = arm.marker_positions()
        for name in arm.camera_names:
            cam = arm.camera(name)
            rgb = arm.render(name)
            assert rgb.shape == (cam.height, cam.width, 3) and rgb.dtype == np.uint8
            for obj in ('hand', 'wrist', 'target'):
                uv, front = cam.project(markers[obj][None])
                if not cam.visible(uv, front)[0]:
                    continue
                mask = marker_mask(rgb, obj)
                assert mask.sum() >= 20, f'{obj} not seen by {arm.name}/{name}'
                ys, xs = np.nonzero(mask)
                errors.append(np.hypot(xs.mean() - uv[0, 0], ys.mean() - uv[0, 1]))
    errors = np.array(errors)
    assert len(errors) >= 8
    # sub-pixel where unoccluded; a link in front of a marker may shift its centroid a little
    assert np.median(errors) < 1.0, errors
    assert np.percentile(errors, 90) < 3.0, errors


def test_marker_colours_are_pure_and_distinct_from_the_scene(arm):
    arm.reset()
    for name in arm.camera_names:
        rgb = arm.render(name)
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        saturated = hsv[..., 1] >= 150
        masks = {obj: marker_mask(rgb, obj) for obj in HUES}
        # every saturated pixel of the scene belongs to one of the markers
        union = masks['target'] | masks['hand'] | masks['wrist']
        assert (saturated & (hsv[..., 2] >= 100) & ~union).sum() == 0
        for obj, mask in masks.items():
            assert mask.sum() > 0, (name, obj)


def test_marker_interiors_have_the_documented_hsv(arm):
    """Interior pixels (by segmentation, eroded by one pixel): H exact, S 255, V >= 250."""
    import mujoco
    seg = mujoco.Renderer(arm.model, arm.config.camera_height, arm.config.camera_width)
    seg.enable_segmentation_rendering()
    m = arm.model
    geoms = {'hand': [m.geom('hand_marker').id], 'wrist': [m.geom('wrist_marker').id],
             'target': [i for i in range(m.ngeom) if m.geom_bodyid[i] == m.body('target').id]}
    arm.reset()
    arm.apply_motor(np.full(arm.n_motors, 0.6))
    arm.settle()
    try:
        for name in arm.camera_names:
            hsv = cv2.cvtColor(arm.render(name), cv2.COLOR_RGB2HSV)
            seg.update_scene(arm.data, name)
            ids = seg.render()[..., 0]
            for obj, g in geoms.items():
                core = cv2.erode(np.isin(ids, g).astype(np.uint8), np.ones((3, 3), np.uint8))
                px = hsv[core.astype(bool)]
                assert len(px) >= 10, (name, obj)
                assert np.all(px[:, 0] == HUES[obj]) and px[:, 1].min() == 255
                assert px[:, 2].min() >= 250
    finally:
        seg.close()


def test_frames_sized_to_their_buffer_are_the_model_buffers_pixel_for_pixel():
    """SceneRenderer renders into a buffer of the image's own size: the same pixels as a
    Renderer on the model's larger offscreen buffer, at any size up to it, and the model
    is left as it was."""
    import mujoco

    from softarm_sim.arms import model_path
    from softarm_sim.cameras import SceneRenderer, Snapshot
    model = mujoco.MjModel.from_xml_path(str(model_path('softarm')))
    data = mujoco.MjData(model)
    data.qpos[:] = np.random.default_rng(1).uniform(-0.4, 0.4, model.nq)
    mujoco.mj_forward(model, data)
    snap = Snapshot(data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy(), 0)
    ours = SceneRenderer(model)
    try:
        for w, h in ((640, 480), (320, 240), (model.vis.global_.offwidth, model.vis.global_.offheight)):
            ref = mujoco.Renderer(model, height=h, width=w)
            try:
                ref.update_scene(data, camera='left')
                assert np.array_equal(ours.render(snap, 'left', w, h), ref.render()), (w, h)
            finally:
                ref.close()
        assert (model.vis.global_.offwidth, model.vis.global_.offheight) == (1280, 960)
    finally:
        ours.close()
