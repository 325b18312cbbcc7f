"""softarm detect --bag: the detector over a camera bag, against the live detector node."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
from geometry_msgs.msg import PointStamped

from helpers import bad_bags
from helpers.ros_graph import RosGraph
from softarm_control.bags.storage import BagReader
from softarm_control.cli.detect import detect_bag
from softarm_control.cli.main import main as softarm
from softarm_control.params.target_detector import load_detector_config
from softarm_control.vision.detector import MarkerDetector
from softarm_core.paths import arm_config
from softarm_msgs import convert, names

CAM = 'overhead'


def detections_of(bag: Path) -> set[tuple[str, int, float, float]]:
    """{(topic, stamp_ns, u, v)} of a detections bag."""
    out = set()
    with BagReader(bag) as reader:
        for msg in reader.messages():
            point = reader.decode(msg)
            out.add((msg.topic, convert.stamp_to_ns(point.header.stamp), point.point.x,
                     point.point.y))
    return out


def test_detect_equals_the_detector_on_each_frame(tmp_path: Path):
    cfg = load_detector_config('planar')
    counts = detect_bag(bad_bags.FIXTURE, tmp_path / 'det', [CAM], cfg.detector,
                        cfg.min_confidence, progress=False)
    want = set()
    detector = MarkerDetector(cfg.detector)
    with BagReader(bad_bags.FIXTURE) as reader:
        frames = list(reader.messages([names.image_raw(CAM)]))
        assert len(frames) == 4
        for msg in frames:
            image = reader.decode(msg)
            for obj, d in detector.detect(convert.image_from_msg(image)).items():
                if d is not None and d.confidence >= cfg.min_confidence:
                    want.add((names.pixel_point(CAM, obj), convert.stamp_to_ns(image.header.stamp),
                              float(d.uv[0]), float(d.uv[1])))
    assert detections_of(tmp_path / 'det') == want
    assert counts[names.pixel_point(CAM, 'hand')] == 4, 'the hand is in every fixture frame'


def test_detect_on_a_bag_of_live_frames_equals_the_detector_live(tmp_path: Path):
    """Frames rendered by the simulator: detected live, and detected from a bag of them."""
    import numpy as np

    from softarm_control.bags.storage import BagWriter, to_cdr
    from softarm_sim.arms import load_arm_config, make_arm
    arm_cfg = load_arm_config('planar')
    arm_cfg.camera_width, arm_cfg.camera_height = 320, 240
    arm = make_arm('planar', arm_cfg)
    cfg = load_detector_config('planar')
    detector = MarkerDetector(cfg.detector)
    live = set()
    topic = names.image_raw(CAM)
    with BagWriter(tmp_path / 'frames') as writer:
        writer.add_topic(topic, 'sensor_msgs/msg/Image')
        for u in ([0.2, 0.5, 0.5], [0.7, 0.3, 0.6], [0.5, 0.8, 0.2]):
            arm.apply_motor(np.array(u))
            arm.settle()
            rgb = arm.render(CAM)
            stamp = arm.time_ns
            for obj, d in detector.detect(rgb).items():
                if d is not None:
                    live.add((names.pixel_point(CAM, obj), stamp, float(d.uv[0]), float(d.uv[1])))
            writer.write(topic, stamp, to_cdr(convert.image_to_msg(rgb, stamp,
                                                                   names.optical_frame(CAM))))
    arm.close()
    detect_bag(tmp_path / 'frames', tmp_path / 'det', [CAM], cfg.detector, progress=False)
    assert len(live) >= 6
    assert detections_of(tmp_path / 'det') == live


@pytest.mark.integration
def test_detect_on_the_bag_equals_the_node_on_replayed_frames(ros_graph: RosGraph,
                                                               tmp_path: Path):
    assert softarm(['detect', '--bag', str(bad_bags.FIXTURE), '--out', str(tmp_path / 'det'),
                    '--arm', 'planar']) == 0
    offline = detections_of(tmp_path / 'det')
    got: list[tuple[str, int, float, float]] = []
    node = ros_graph.probe.node
    from softarm_control.ros.runtime import qos_profile
    from softarm_msgs.qos import STATE

    def keep(topic: str, msg: PointStamped) -> None:
        got.append((topic, convert.stamp_to_ns(msg.header.stamp), msg.point.x, msg.point.y))

    subs = [node.create_subscription(PointStamped, names.pixel_point(CAM, o),
                                     lambda m, t=names.pixel_point(CAM, o): keep(t, m),
                                     qos_profile(STATE)) for o in names.OBJECTS]
    ros_graph.start('target_detector', '--ros-args', '--params-file', str(arm_config('planar')),
                    name='detector')
    ros_graph.probe.wait_for_subscribers(names.image_raw(CAM), timeout=30)
    # The player waits until it sees the detector's subscription, then a little more: the
    # detector's side of the match can lag on a loaded machine, and a best-effort frame sent
    # before it is lost (a fresh-clone run lost the first of the four frames that way).
    ros_graph.start('bag_replay', str(bad_bags.FIXTURE), '--rate', '20', '--topics',
                    names.image_raw(CAM), names.camera_info(CAM), names.camera_pose(CAM),
                    '--wait-for-subscribers', '10', '--delay', '1.5', name='replay')
    assert ros_graph.procs['replay'].wait(timeout=60) == 0, ros_graph.logs()
    deadline = time.monotonic() + 10
    while len(got) < len(offline) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.3)
    for sub in subs:
        node.destroy_subscription(sub)
    assert len(offline) == 12
    assert set(got) == offline, ros_graph.logs()
    assert len(got) == len(offline), 'every detection once'


@pytest.mark.parametrize('make, match', [
    (lambda tmp: tmp / 'nope', 'no such bag'),
    (bad_bags.truncated, 'cannot open bag'),
    (bad_bags.no_metadata, 'no metadata.yaml'),
    (bad_bags.unknown_type, r'no camera/<cam>/image_raw topic'),
])
def test_cli_bad_bags_leave_nothing(tmp_path: Path, capsys, make, match):
    bag = make(tmp_path)
    before = set(tmp_path.iterdir())
    assert softarm(['detect', '--bag', str(bag), '--out', str(tmp_path / 'det')]) == 1
    err = capsys.readouterr().err
    assert 'softarm detect: error:' in err and str(bag) in err and re.search(match, err), err
    assert set(tmp_path.iterdir()) == before, 'nothing half-written'


def test_cli_refuses_existing_output_and_missing_camera(tmp_path: Path, capsys):
    (tmp_path / 'det').mkdir()
    assert softarm(['detect', '--bag', str(bad_bags.FIXTURE), '--out', str(tmp_path / 'det')]) == 1
    assert 'exists already' in capsys.readouterr().err
    assert softarm(['detect', '--bag', str(bad_bags.FIXTURE), '--out', str(tmp_path / 'd2'),
                    '--cameras', 'left']) == 1
    assert "missing topic(s) ['camera/left/image_raw']" in capsys.readouterr().err
    assert not (tmp_path / 'd2').exists()
