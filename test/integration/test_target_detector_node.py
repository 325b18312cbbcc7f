"""The target_detector node as a real process over real DDS, fed synthetic frames by the probe."""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
import yaml
from geometry_msgs.msg import PointStamped, PoseStamped
from sensor_msgs.msg import CameraInfo, Image

from softarm_control.ros.runtime import qos_profile
from softarm_control.vision.stereo import CalibratedCamera
from softarm_core.paths import arm_config
from softarm_msgs import convert, names, qos

pytestmark = pytest.mark.integration

# 320x240 frames: a 640x480 rgb8 frame (921,600 bytes) is larger than Fast DDS's default
# shared-memory segment (512 KiB) and goes as UDP fragments, of which best effort loses many
# (see config/fastdds.xml and the bench, which measures 640x480 both ways).
W, H = 320, 240
K = np.array([[290.0, 0.0, 159.5], [0.0, 290.0, 119.5], [0.0, 0.0, 1.0]])
COLORS = {'target': (255, 0, 0), 'hand': (0, 255, 0), 'wrist': (0, 0, 255)}
CAMS = ('left', 'right')


def look_at(position, target=(0.0, 0.3, 0.8)) -> np.ndarray:
    z = np.asarray(target, float) - np.asarray(position, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, (0.0, 0.0, 1.0))
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


RIG = {name: CalibratedCamera(K, np.array(p), look_at(p))
       for name, p in (('left', (-0.6, 2.1, 1.4)), ('right', (0.6, 2.1, 1.4)))}


def frame(cam: CalibratedCamera, points: dict[str, np.ndarray]) -> tuple[np.ndarray, dict]:
    """A grey frame with an antialiased disc at each point's projection, and the pixels."""
    img = np.full((H, W, 3), 90, np.uint8)
    uvs = {}
    for obj, p in points.items():
        uv = cam.project(p)
        uvs[obj] = uv
        c = tuple(int(round(x * 256)) for x in uv)
        cv2.circle(img, c, 6 * 256, COLORS[obj], -1, cv2.LINE_AA, 8)
    return img, uvs


class Feed:
    """Publishes calibration, poses and frames from the probe."""

    def __init__(self, graph) -> None:
        probe = graph.probe
        self.img = {c: probe.publisher(names.image_raw(c), Image, qos.IMAGE) for c in CAMS}
        self.info = {c: probe.publisher(names.camera_info(c), CameraInfo, qos.IMAGE) for c in CAMS}
        self.pose = {c: probe.publisher(names.camera_pose(c), PoseStamped, qos.LATCHED) for c in CAMS}
        for c in CAMS:
            self.pose[c].publish(convert.pose_to_msg(RIG[c].position, RIG[c].rotation, 0))
            probe.wait_for_subscribers(names.image_raw(c), timeout=20)

    def send(self, cam: str, rgb: np.ndarray, stamp_ns: int, info: bool = True) -> None:
        if info:
            self.info[cam].publish(convert.camera_info_to_msg(K, W, H, stamp_ns, names.optical_frame(cam)))
        self.img[cam].publish(convert.image_to_msg(rgb, stamp_ns, names.optical_frame(cam)))


def collector(probe, topic, msg_type=PointStamped, spec=qos.STATE) -> list:
    got: list = []
    probe.node.create_subscription(msg_type, topic, got.append, qos_profile(spec))
    return got


def start_detector(graph, **overrides):
    """The node with config/limb3d.yaml, and `overrides` of its section from a second file
    (`-p` sets `/**` keys, which the node's own section of the first file would beat)."""
    params = {'camera_timeout_s': 1.0, **overrides}
    path = graph.log_dir / 'overrides.yaml'
    path.write_text(yaml.safe_dump({'target_detector': {'ros__parameters': params}}))
    graph.start('target_detector', '--ros-args', '--params-file', str(arm_config('limb3d')),
                '--params-file', str(path), name='target_detector')
    graph.wait_for_topics([names.pixel_point('left', 'hand'), names.visual_point('hand')], timeout=30)


def wait_until(cond, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.05)
    return cond()


def test_pixels_and_world_points_with_the_image_stamps(ros_graph):
    start_detector(ros_graph, annotate=True)
    probe = ros_graph.probe
    px = {c: collector(probe, names.pixel_point(c, 'hand')) for c in CAMS}
    world = collector(probe, names.visual_point('hand'))
    target_px = collector(probe, names.pixel_point('left', 'target'))
    annotated = collector(probe, names.annotated_image('left'), Image, qos.IMAGE)
    feed = Feed(ros_graph)
    rng = np.random.default_rng(0)
    truth = {}
    # Best-effort frames into a 2-deep queue: a loaded machine drops some. What arrives must
    # be right; how much arrives is only required to be enough to check it.
    for i in range(16):
        stamp = 1_000_000_000 + i * 100_000_000
        points = {'hand': rng.uniform([-0.15, 0.2, 0.6], [0.15, 0.4, 0.9]),
                  'wrist': rng.uniform([-0.15, 0.2, 0.6], [0.15, 0.4, 0.9])}
        for c in CAMS:
            img, uvs = frame(RIG[c], points)
            truth[c, stamp] = uvs['hand']
            feed.send(c, img, stamp)
        truth['world', stamp] = points['hand']
        time.sleep(0.15)
    assert wait_until(lambda: len(world) >= 5 and all(len(px[c]) >= 5 for c in CAMS), 20), \
        (len(world), {c: len(px[c]) for c in CAMS}, ros_graph.logs())
    for c in CAMS:
        for msg in px[c]:
            uv, stamp = convert.pixel_from_msg(msg)
            assert (c, stamp) in truth, 'a pixel point must carry its image stamp'
            assert np.linalg.norm(uv - truth[c, stamp]) < 0.3
            assert msg.point.z == 0.0 and msg.header.frame_id == names.optical_frame(c)
    for msg in world:
        p, stamp = convert.point_from_msg(msg)
        assert msg.header.frame_id == names.WORLD_FRAME
        assert np.linalg.norm(p - truth['world', stamp]) < 2e-3
    assert target_px == [], 'no target in the frames: nothing may be published'
    assert wait_until(lambda: len(annotated) > 0)
    assert convert.image_from_msg(annotated[-1]).shape == (H, W, 3)

    # Frames of different stamps are never mixed: left and right disagree -> no world point.
    time.sleep(0.5)
    n_world, n_right = len(world), len(px['right'])
    points = {'hand': np.array([0.0, 0.3, 0.8])}
    for k in range(14):
        feed.send('left', frame(RIG['left'], points)[0], 5_000_000_000 + k * 1000)
        feed.send('right', frame(RIG['right'], points)[0], 5_000_000_500 + k * 1000)
        time.sleep(0.15)
    assert wait_until(lambda: len(px['right']) >= n_right + 3, 20)
    time.sleep(1.0)
    assert len(world) == n_world, [convert.point_from_msg(m)[1] for m in world[n_world:]]
    # ... and the node says why, rather than living on without a world point.
    assert "cameras ['left', 'right']: no frames of one stamp" in ros_graph.log('target_detector')
    ros_graph.assert_alive()


def test_bad_input_and_a_silent_camera(ros_graph):
    start_detector(ros_graph)
    probe = ros_graph.probe
    px = collector(probe, names.pixel_point('left', 'hand'))
    world = collector(probe, names.visual_point('hand'))
    feed = Feed(ros_graph)
    good, _ = frame(RIG['left'], {'hand': np.array([0.0, 0.3, 0.8])})
    bad = []
    mono = Image(encoding='mono8', height=H, width=W, step=W)
    mono.data = bytes(W * H)
    bad.append(mono)
    short = convert.image_to_msg(good, 1, 'x')
    short.data = bytes(short.data)[:-7]                   # odd size: data shorter than step*height
    bad.append(short)
    bad.append(Image(encoding='rgb8', height=0, width=0, step=0))
    bad.append(convert.image_to_msg(np.zeros((3, 3, 3), np.uint8), 1, 'x'))  # too small
    for k in range(3):
        for msg in bad:
            feed.img['left'].publish(msg)
            time.sleep(0.05)  # the image queue keeps the newest 2: no bursts
    # Bad camera_info: all-zero K (uncalibrated). Frames of the left camera still give pixels.
    zero_info = convert.camera_info_to_msg(K, W, H, 1, 'x')
    zero_info.k = [0.0] * 9
    feed.info['left'].publish(zero_info)
    for k in range(15):
        feed.send('left', good, 2_000_000_000 + k, info=False)
        feed.send('right', frame(RIG['right'], {'hand': np.array([0.0, 0.3, 0.8])})[0], 2_000_000_000 + k)
        time.sleep(0.1)
    assert wait_until(lambda: len(px) >= 3, 20), ros_graph.log('target_detector')
    time.sleep(0.3)
    assert world == [], 'left has no valid camera_info: no world point'
    # The right camera stops; the left goes on. The node warns and keeps going.
    for k in range(30):
        feed.send('left', good, 3_000_000_000 + k)
        time.sleep(0.05)
    ros_graph.assert_alive()
    log = ros_graph.log('target_detector')
    for text in ("'mono8' is not supported", 'image.data', 'empty', 'too small',
                 'camera left: no valid camera/left/camera_info', 'camera right: stopped publishing'):
        assert text in log, (text, log)
    assert 'Traceback' not in log
