"""The camera node over real DDS: a generated MJPG video as image_raw, camera_info from a ROS
calibration file, the pose from an extrinsics file; and the detector on its frames."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PointStamped, PoseStamped
from sensor_msgs.msg import CameraInfo, Image

from softarm_control.ros.runtime import qos_profile
from softarm_msgs import convert, names, qos

pytestmark = pytest.mark.integration

W, H, FPS, N = 320, 240, 20.0, 40   # 320x240: fits Fast DDS's default shared-memory segment
K = [300.0, 0.0, 160.5, 0.0, 301.0, 119.0, 0.0, 0.0, 1.0]


def disc_centre(i: int) -> tuple[float, float]:
    return 60.0 + 5.0 * i, 120.0 + 30.0 * np.sin(i / 6)


def write_video(path) -> None:
    out = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*'MJPG'), FPS, (W, H))
    assert out.isOpened()
    for i in range(N):
        bgr = np.full((H, W, 3), 90, np.uint8)
        u, v = disc_centre(i)
        cv2.circle(bgr, (int(u * 16), int(v * 16)), 10 * 16, (0, 255, 0), -1, cv2.LINE_AA, 4)
        out.write(bgr)
    out.release()


def write_params(tmp_path, **camera) -> str:
    cal = {'image_width': W, 'image_height': H, 'camera_name': 'left',
           'camera_matrix': {'rows': 3, 'cols': 3, 'data': K},
           'distortion_model': 'plumb_bob',
           'distortion_coefficients': {'rows': 1, 'cols': 5, 'data': [0.0] * 5},
           'rectification_matrix': {'rows': 3, 'cols': 3, 'data': [1, 0, 0, 0, 1, 0, 0, 0, 1]},
           'projection_matrix': {'rows': 3, 'cols': 4, 'data': K[:3] + [0] + K[3:6] + [0] + K[6:] + [0]}}
    (tmp_path / 'left.yaml').write_text(yaml.safe_dump(cal))
    (tmp_path / 'left_pose.yaml').write_text(yaml.safe_dump(
        {'camera_name': 'left', 'position': [-0.6, 2.1, 1.4], 'orientation': [0.0, 0.0, 0.0, 1.0]}))
    write_video(tmp_path / 'clip.avi')
    params = {'camera': 'left', 'source': str(tmp_path / 'clip.avi'),
              'calibration_file': str(tmp_path / 'left.yaml'),
              'extrinsics_file': str(tmp_path / 'left_pose.yaml'), **camera}
    path = tmp_path / 'camera.yaml'
    path.write_text(yaml.safe_dump({
        'camera': {'ros__parameters': params},
        'target_detector': {'ros__parameters': {'cameras': ['left']}}}))
    return str(path)


def test_video_file_calibration_and_pose(ros_graph, tmp_path):
    params = write_params(tmp_path, loop=True)
    probe = ros_graph.probe
    images, infos, px = [], [], []
    probe.node.create_subscription(Image, names.image_raw('left'), images.append, qos_profile(qos.IMAGE))
    probe.node.create_subscription(CameraInfo, names.camera_info('left'), infos.append, qos_profile(qos.IMAGE))
    probe.node.create_subscription(PointStamped, names.pixel_point('left', 'hand'), px.append,
                                   qos_profile(qos.STATE))
    ros_graph.start('target_detector', '--ros-args', '--params-file', params, name='target_detector')
    started_ns = time.time_ns()         # the camera stamps with the system clock
    ros_graph.start('camera', '--ros-args', '--params-file', params, name='camera')
    ros_graph.wait_for_topics([names.image_raw('left'), names.camera_info('left')], timeout=30)
    pose = probe.wait_for_message(names.camera_pose('left'), PoseStamped, timeout=10, qos=qos.LATCHED)
    position, rotation = convert.pose_from_msg(pose)
    assert np.allclose(position, [-0.6, 2.1, 1.4]) and np.allclose(rotation, np.eye(3))
    deadline = time.monotonic() + 40   # generous: a loaded 2-core machine drops best effort
    while (len(images) < N + 5 or len(px) < 10) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert len(images) >= N + 5, (len(images), ros_graph.logs())   # > N: it loops
    img = convert.image_from_msg(images[-1])
    assert img.shape == (H, W, 3) and images[-1].encoding == 'rgb8'
    assert img[5, 5].tolist() == pytest.approx([90, 90, 90], abs=3)   # grey, not BGR-swapped
    k, d, w, h = convert.camera_info_from_msg(infos[-1])
    assert np.allclose(k.ravel(), K) and (w, h) == (W, H)
    # camera_info goes with every frame, same stamp (both best effort: a few may be lost).
    info_stamps = {convert.stamp_to_ns(m.header.stamp) for m in infos}
    matched = sum(convert.stamp_to_ns(m.header.stamp) in info_stamps for m in images)
    assert matched >= 0.5 * len(images), (matched, len(images), len(infos))
    image_stamps = {convert.stamp_to_ns(m.header.stamp) for m in images}
    # The detector finds the disc in the (MJPG-compressed) frames, with their stamps.
    truth = [disc_centre(i) for i in range(N)]
    assert len(px) >= 10, ros_graph.logs()
    # Each detection carries the stamp of its frame; the probe (best effort, like the
    # detector) may have missed some of those frames, so most, not all, are among its own.
    px_stamps = [convert.pixel_from_msg(msg)[1] for msg in px]
    # detections carry their frame's stamp (the probe, best effort, misses some frames)
    assert sum(s in image_stamps for s in px_stamps) >= 5, (px_stamps, image_stamps)
    # No stale or made-up stamps: every one from a frame taken since the camera started.
    # (Not the probe's first frame: under load the detector was discovered a second before
    # the probe, and detected frames the probe never got.)
    lo, hi = started_ns, time.time_ns()
    assert all(lo <= s <= hi for s in px_stamps), (px_stamps, lo, hi)
    for msg in px:
        uv, _ = convert.pixel_from_msg(msg)
        assert min(np.hypot(uv[0] - u, uv[1] - v) for u, v in truth) < 0.5


def test_sync_grid_gives_the_cameras_of_a_rig_equal_stamps(ros_graph, tmp_path):
    """Two cameras with `sync: grid` (as config/hardware.yaml has them): frames stamped with
    points of one 10 Hz wall-clock grid, so left and right share stamps and stereo pairs
    them; without it each node stamps its own capture time and no stamp is shared."""
    write_params(tmp_path)
    period = 100_000_000
    sections = {}
    for cam, sync in (('left', 'grid'), ('right', 'grid'), ('free', 'none')):
        sections[f'camera_{cam}'] = {'ros__parameters': {
            'camera': cam, 'source': str(tmp_path / 'clip.avi'), 'loop': True, 'rate_hz': 10.0,
            'sync': sync}}
    params = tmp_path / 'rig.yaml'
    params.write_text(yaml.safe_dump(sections))
    stamps = {cam: [] for cam in ('left', 'right', 'free')}
    for cam, got in stamps.items():
        ros_graph.probe.node.create_subscription(
            Image, names.image_raw(cam), lambda m, got=got: got.append(convert.stamp_to_ns(m.header.stamp)),
            qos_profile(qos.IMAGE))
    for cam in stamps:
        ros_graph.start('camera', '--ros-args', '-r', f'__node:=camera_{cam}', '--params-file',
                        str(params), name=f'camera_{cam}')
    deadline = time.monotonic() + 40
    while min(len(v) for v in stamps.values()) < 15 and time.monotonic() < deadline:
        time.sleep(0.1)
    assert min(len(v) for v in stamps.values()) >= 15, ({c: len(v) for c, v in stamps.items()},
                                                         ros_graph.logs())
    assert all(s % period == 0 for cam in ('left', 'right') for s in stamps[cam])
    shared = set(stamps['left']) & set(stamps['right'])
    assert len(shared) >= 0.5 * min(len(stamps['left']), len(stamps['right'])), stamps
    assert not set(stamps['free']) & (set(stamps['left']) | set(stamps['right']))
    ros_graph.assert_alive()


def test_bad_source_and_calibration_give_one_line_errors(ros_graph, tmp_path):
    params = write_params(tmp_path, source=str(tmp_path / 'missing.avi'))
    proc = ros_graph.start('camera', '--ros-args', '--params-file', params, name='cam1')
    assert proc.wait(timeout=20) == 2
    assert 'no such video file' in ros_graph.log('cam1') and 'Traceback' not in ros_graph.log('cam1')
    (tmp_path / 'left.yaml').write_text('image_width: 320\n')
    params = write_params(tmp_path)
    (tmp_path / 'left.yaml').write_text('image_width: 320\nimage_height: 240\n')
    proc = ros_graph.start('camera', '--ros-args', '--params-file', params, name='cam2')
    assert proc.wait(timeout=20) == 2
    assert "missing key 'camera_matrix'" in ros_graph.log('cam2')
    params = write_params(tmp_path, sync='trigger', rate_hz=10.0)
    proc = ros_graph.start('camera', '--ros-args', '--params-file', params, name='cam3')
    assert proc.wait(timeout=20) == 2
    assert "sync: 'trigger' is not one of ['none', 'grid']" in ros_graph.log('cam3')
    assert 'Traceback' not in ros_graph.log('cam3')
