"""`softarm detect --bag FILE --out DIR`: run the marker detector over a camera bag.

Every `camera/<cam>/image_raw` frame goes through `detector.MarkerDetector` exactly as the
`target_detector` node does it (same config section, same confidence cut), and each object
found becomes a `camera/<cam>/<object>_px` message (PointStamped, x=u, y=v, the image's
stamp and frame) at the image's bag time, in a new bag. A frame the node would drop (bad
encoding or size) is dropped here too, with a count. The output bag appears only when
complete (written in a temporary folder, then renamed); DIR must not exist.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from pathlib import Path

from softarm_control.bags.storage import (
    STORAGES,
    BagError,
    BagReader,
    BagWriter,
    offered_qos,
    to_cdr,
)
from softarm_control.experiment.progress import Progress
from softarm_control.params.target_detector import load_detector_config
from softarm_control.vision.detector import DetectorConfig, FrameError, MarkerDetector
from softarm_core.config import ConfigError
from softarm_msgs import convert, names, qos
from softarm_msgs.errors import MessageError

IMAGE_TYPE = 'sensor_msgs/msg/Image'
PIXEL_TYPE = 'geometry_msgs/msg/PointStamped'
_IMAGE_TOPIC = re.compile(r'^/?camera/([A-Za-z0-9_]+)/image_raw$')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--bag', required=True, help='camera bag (rosbag2 folder or file)')
    parser.add_argument('--out', required=True, type=Path, help='bag folder to create')
    parser.add_argument('--arm', help='use the target_detector section of config/<arm>.yaml '
                                      '(default: the detector defaults, every camera)')
    parser.add_argument('--config', type=Path, help='parameter file instead of config/<arm>.yaml')
    parser.add_argument('--cameras', nargs='+', help='cameras to run on (default: the config\'s, '
                                                     'or every camera with image_raw in the bag)')
    parser.add_argument('-s', '--storage', choices=sorted(STORAGES), default='sqlite3')


def bag_cameras(reader: BagReader) -> list[str]:
    return sorted(m.group(1) for t in reader.topics if (m := _IMAGE_TOPIC.match(t)))


def detect_bag(bag: str | Path, out: str | Path, cameras: Sequence[str] | None = None,
               config: DetectorConfig | None = None, min_confidence: float = 0.0,
               storage: str = 'sqlite3', progress: bool = True) -> dict[str, int]:
    """Detections of every frame of `bag` into the new bag `out`. Returns counts per topic
    (and 'dropped_frames')."""
    detector = MarkerDetector(config)
    with BagReader(bag) as reader:
        cams = list(cameras) if cameras else bag_cameras(reader)
        if not cams:
            raise BagError(f'{reader.path}: no camera/<cam>/image_raw topic in the bag; it has '
                           f'{sorted(reader.topics)}')
        topics = [names.image_raw(c) for c in cams]
        reader.require(topics, IMAGE_TYPE)
        cam_of = {names.image_raw(c): c for c in cams}
        counts: dict[str, int] = {'dropped_frames': 0}
        total = sum(reader.topics[t].count for t in topics)
        bar = Progress(total, 'detecting', enabled=progress)
        spec = qos.STATE
        with BagWriter(out, storage) as writer:
            for cam in cams:
                for obj in names.OBJECTS:
                    writer.add_topic(names.pixel_point(cam, obj), PIXEL_TYPE,
                                     [offered_qos(spec.depth, spec.reliable, spec.latched)])
            for i, msg in enumerate(reader.messages(topics)):
                cam = cam_of[msg.topic]
                image = reader.decode(msg)
                try:
                    detections = detector.detect(convert.image_from_msg(image))
                except (MessageError, FrameError) as exc:
                    counts['dropped_frames'] += 1
                    print(f'\nsoftarm detect: {msg.topic} at t={msg.timestamp_ns} ns: frame '
                          f'dropped: {exc}', file=sys.stderr)
                    continue
                stamp = convert.stamp_to_ns(image.header.stamp)
                frame_id = image.header.frame_id or names.optical_frame(cam)
                for obj, d in detections.items():
                    if d is None or d.confidence < min_confidence:
                        continue
                    topic = names.pixel_point(cam, obj)
                    writer.write(topic, msg.timestamp_ns,
                                 to_cdr(convert.point_to_msg(d.uv, stamp, frame_id)))
                    counts[topic] = counts.get(topic, 0) + 1
                bar.update(i + 1)
        bar.close(f'{sum(v for k, v in counts.items() if k != "dropped_frames")} detections')
    return counts


def run(args: argparse.Namespace) -> int:
    try:
        config, cameras, min_conf = None, args.cameras, 0.0
        if args.arm or args.config:
            cfg = load_detector_config(args.arm or 'planar', args.config)
            config, min_conf = cfg.detector, cfg.min_confidence
            cameras = cameras or cfg.cameras
        counts = detect_bag(args.bag, args.out, cameras, config, min_conf, args.storage)
    except (BagError, ConfigError, FileNotFoundError) as exc:
        print(f'softarm detect: error: {exc}', file=sys.stderr)
        return 1
    print(f'softarm detect: {counts} -> {args.out}', file=sys.stderr)
    return 0
