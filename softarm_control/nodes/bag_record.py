"""`bag_record -o DIR [-s sqlite3|mcap] [--max-bag-duration S] [--max-bag-size BYTES] [--cameras CAM...] [TOPIC...]`:
record topics to a rosbag2.

Like `ros2 bag record`: topics are subscribed once a publisher shows up on the graph (the
type and QoS come from the publishers; reliable / transient local only if every publisher
offers it), messages are stored as the CDR bytes received (`raw=True`) with the
middleware's receive time (or the sim clock with `--ros-args -p use_sim_time:=true`). With no TOPIC,
the contract's topics are recorded (`softarm_control.bags.topics`). Topics are stored fully
qualified (`/joint_states`). The bag is one storage file unless `--max-bag-duration` or
`--max-bag-size` ask for splits (`storage.RecordingWriter`); the open file is made durable
twice a second, so a SIGKILL loses at most about a second (with what was still queued), and
`softarm bag-reindex DIR` (run by bag_replay and `softarm train` themselves) makes the rest
a complete bag. DIR must not exist.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from softarm_control.bags.storage import (
    STORAGES,
    BagError,
    RecordingWriter,
    message_class,
    offered_qos,
    type_hash,
)
from softarm_control.bags.topics import is_default_topic
from softarm_control.ros.options import init_rclpy, parse_node_args
from softarm_control.ros.runtime import qos_profile
from softarm_msgs.qos import QosSpec


class BagRecordNode(Node):
    def __init__(self, bag: RecordingWriter, topics: list[str] | None,
                 cameras: list[str] | None) -> None:
        super().__init__('bag_record')
        self.bag = bag
        self.wanted = None if topics is None else {t.lstrip('/') for t in topics}
        self.cameras = cameras
        self.subs: dict[str, Any] = {}
        self.refused: set[str] = set()
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        self.create_timer(0.1, self._discover)
        self.create_timer(0.1, self.bag.tick)
        self._discover()

    def _is_wanted(self, topic: str) -> bool:
        if self.wanted is not None:
            return topic in self.wanted
        return is_default_topic(topic, self.cameras)

    def _discover(self) -> None:
        for full, types in self.get_topic_names_and_types():
            topic = full.lstrip('/')
            if topic in self.subs or topic in self.refused or not self._is_wanted(topic):
                continue
            pubs = self.get_publishers_info_by_topic(full)
            if not pubs:
                continue
            try:
                self._subscribe(topic, types, pubs)
            except BagError as exc:
                self.refused.add(topic)
                self.get_logger().error(f'not recording {topic}: {exc}')

    def _subscribe(self, topic: str, types: list[str], pubs: list[Any]) -> None:
        if len(types) != 1:
            raise BagError(f'publishers disagree on the type: {types}')
        msgtype = types[0]
        want = type_hash(msgtype)  # BagError if the typestore does not know the type
        got = {str(p.topic_type_hash) for p in pubs} - {'', 'INVALID'}
        if got and got != {want}:
            raise BagError(f'type hash {sorted(got)} of {msgtype} differs from the Kilted '
                           f'typestore ({want}): the bag could not be decoded')
        reliable = all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
        latched = all(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
        depth = max([p.qos_profile.depth for p in pubs if p.qos_profile.depth > 0] or [10])
        # A deep queue: a burst (or a slow flush or file close) must not overflow the history.
        spec = QosSpec(depth=max(depth, 1000 if reliable else 100), reliable=reliable,
                       latched=latched)
        self.bag.add_topic(topic, msgtype, [offered_qos(depth, reliable, latched)])
        self.subs[topic] = self.create_subscription(
            message_class(msgtype), topic,
            lambda data, info, t=topic: self._on_message(t, data, info),
            qos_profile(spec), raw=True)
        self.get_logger().info(f'recording {topic} [{msgtype}]')

    def _on_message(self, topic: str, data: bytes, info: Any) -> None:
        # The middleware's receive time, so a busy executor does not skew the timing; with
        # use_sim_time the (sim) clock at take time instead, as the wire stamp is wall time.
        stamp = self.get_clock().now().nanoseconds if self.sim_time \
            else int(info['received_timestamp'])
        self.bag.write(topic, stamp, data)


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='bag_record', description=__doc__.splitlines()[0])
    parser.add_argument('topics', nargs='*', metavar='TOPIC',
                        help='topics to record (default: the contract topics)')
    parser.add_argument('-o', '--output', required=True, metavar='DIR',
                        help='bag folder to create (must not exist)')
    parser.add_argument('-s', '--storage', choices=sorted(STORAGES), default='sqlite3')
    parser.add_argument('--cameras', nargs='+', metavar='CAM',
                        help='with the default topics: only these cameras (default: any)')
    # As `ros2 bag record`: one file unless a split is asked for.
    parser.add_argument('-d', '--max-bag-duration', type=float, default=0.0, metavar='S',
                        help='start a new storage file every S seconds (0 = one file)')
    parser.add_argument('-b', '--max-bag-size', type=int, default=0, metavar='BYTES',
                        help='start a new storage file once the open one has BYTES (0 = one file)')
    return parser


def main(args: list[str] | None = None) -> int:
    cli, ros_args = parse_node_args(make_parser(), args)
    try:
        # Durable twice a second: a SIGKILL loses at most half a second of what was written,
        # plus what a busy recorder had not taken from the middleware yet.
        bag = RecordingWriter(cli.output, cli.storage, max_duration_s=cli.max_bag_duration,
                              max_size_bytes=cli.max_bag_size, flush_s=0.5)
    except BagError as exc:
        print(f'[bag_record] error: {exc}', file=sys.stderr)
        return 1
    stop = init_rclpy(ros_args)   # our own SIGINT / SIGTERM handling (see there)
    node = None
    code = 0
    executor = SingleThreadedExecutor()
    try:
        node = BagRecordNode(bag, cli.topics or None, cli.cameras)
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        drain(executor, bag)
    except BagError as exc:
        print(f'[bag_record] error: {exc}', file=sys.stderr)
        code = 1
    finally:
        bag.close()
        print(f'[bag_record] {bag.message_count} messages on {len(node.subs) if node else 0} '
              f'topic(s) in {bag.files} file(s) -> {bag.path}', file=sys.stderr, flush=True)
        executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def drain(executor: SingleThreadedExecutor, bag: RecordingWriter, quiet_s: float = 0.2,
          limit_s: float = 5.0) -> None:
    """Take what is still queued: until no message came for `quiet_s` (at most `limit_s`)."""
    deadline = time.monotonic() + limit_s
    last_count, quiet_since = bag.message_count, time.monotonic()
    while rclpy.ok() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
        if bag.message_count != last_count:
            last_count, quiet_since = bag.message_count, time.monotonic()
        elif time.monotonic() - quiet_since >= quiet_s:
            return

if __name__ == '__main__':
    sys.exit(main())
