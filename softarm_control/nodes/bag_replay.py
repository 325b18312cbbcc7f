"""`bag_replay DIR [--rate R] [--loop] [--clock [HZ]] [--topics T...] [--remap FROM:=TO ...]
[--start-offset S]`: republish a bag with its original timing (like `ros2 bag play`).

Messages go out as the recorded CDR bytes (rclpy `Publisher.publish(bytes)`), with the QoS
the recording saw. `--clock` publishes `clock` from the bag's times, so the graph can run
with `use_sim_time:=true` on recorded data. Timing and options: `bag_playback.Player`.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from softarm_control.bags.playback import Player, PlayOptions, parse_remaps
from softarm_control.bags.storage import BagError, BagReader, message_class
from softarm_control.ros.options import init_rclpy, parse_node_args
from softarm_control.ros.runtime import health
from softarm_msgs import names, qos
from softarm_msgs.convert import clock_msg


class BagReplayNode(Node):
    """Publishers for the player's outputs (and `clock`); the player drives them."""

    def __init__(self, player: Player, with_clock: bool, stop: threading.Event) -> None:
        super().__init__('bag_replay')
        self.player = player
        self.stop = stop
        # Guarded: a failed publish is counted and warned about, and playback goes on.
        pub = health(self).publisher
        self.pubs: dict[str, Any] = {}
        for out in player.outputs.values():
            self.pubs[out.topic] = pub(message_class(out.msgtype), out.topic, out.qos)
        self.clock_pub = pub(Clock, names.CLOCK, qos.CLOCK) if with_clock else None

    def publish(self, topic: str, data: bytes) -> None:
        self.pubs[topic].publish(data)

    def publish_clock(self, stamp_ns: int) -> None:
        assert self.clock_pub is not None
        self.clock_pub.publish(serialize_message(clock_msg(stamp_ns)))

    def wait_for_subscribers(self, timeout_s: float) -> None:
        """Until every publisher (`clock` too, if published) has a subscriber, at most
        `timeout_s` (then a warning)."""
        deadline = time.monotonic() + timeout_s
        pubs = {**self.pubs, **({names.CLOCK: self.clock_pub} if self.clock_pub else {})}
        while rclpy.ok() and not self.stop.is_set():
            lonely = [t for t, p in pubs.items() if p.get_subscription_count() == 0]
            if not lonely:
                return
            if time.monotonic() > deadline:
                self.get_logger().warning(f'no subscriber after {timeout_s:.1f} s on {lonely}; '
                                          'playing anyway')
                return
            time.sleep(0.02)


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='bag_replay', description=__doc__.splitlines()[0])
    parser.add_argument('bag', metavar='DIR', help='rosbag2 folder (or a .db3 / .mcap file)')
    parser.add_argument('-r', '--rate', type=float, default=1.0,
                        help='time factor (2 = twice as fast; 0 = as fast as possible)')
    parser.add_argument('-l', '--loop', action='store_true', help='play again and again')
    parser.add_argument('--clock', nargs='?', type=float, const=100.0, default=None,
                        metavar='HZ', help='publish clock from the bag times (at HZ, default 100)')
    parser.add_argument('--topics', nargs='+', metavar='T', help='only these topics')
    parser.add_argument('--remap', nargs='+', default=[], metavar='FROM:=TO',
                        help='publish bag topic FROM as TO')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='start S seconds into the bag')
    parser.add_argument('-d', '--delay', type=float, default=0.0, metavar='S',
                        help='sleep S seconds after creating the publishers')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                        help='before playing, wait up to S seconds until every topic (and '
                             '/clock with --clock) has a subscriber')
    return parser


def main(args: list[str] | None = None) -> int:
    cli, ros_args = parse_node_args(make_parser(), args)
    reader = None
    try:
        opts = PlayOptions(rate=cli.rate, loop=cli.loop, start_offset_s=cli.start_offset,
                           topics=tuple(cli.topics) if cli.topics else None,
                           remap=parse_remaps(cli.remap), clock_hz=cli.clock or 100.0)
        reader = BagReader(cli.bag, recover=True)
        if reader.recovered:
            print(f'[bag_replay] {cli.bag}: an interrupted recording, reindexed first '
                  '(softarm bag-reindex)', file=sys.stderr)
        player = Player(reader, opts)
        for topic, out in player.outputs.items():
            try:
                message_class(out.msgtype)  # unknown type: say so before anything goes out
            except BagError as exc:
                raise BagError(f'{reader.path}: topic {topic!r}: {exc}') from None
    except BagError as exc:
        print(f'[bag_replay] error: {exc}', file=sys.stderr)
        if reader is not None:
            reader.close()
        return 1
    stop = init_rclpy(ros_args)   # our own SIGINT / SIGTERM handling (see there)
    node = None
    code = 0
    executor = SingleThreadedExecutor()
    spinner = None
    try:
        node = BagReplayNode(player, with_clock=cli.clock is not None, stop=stop)
        executor.add_node(node)
        # Spin in the background (parameters, graph); playback timing stays in this thread.
        spinner = threading.Thread(target=_spin, args=(executor,), daemon=True)
        spinner.start()
        if cli.wait_for_subscribers > 0:
            node.wait_for_subscribers(cli.wait_for_subscribers)
        if cli.delay > 0:
            stop.wait(cli.delay)
        stats = player.run(node.publish, node.publish_clock if node.clock_pub else None,
                           stop=lambda: stop.is_set() or not rclpy.ok(), progress=True)
        print(f'[bag_replay] {stats.messages} messages in {stats.wall_s:.3f} s '
              f'({stats.rate_hz:.0f} msg/s), {stats.passes} pass(es), '
              f'max lateness {stats.max_late_s * 1e3:.2f} ms', file=sys.stderr, flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except BagError as exc:
        print(f'[bag_replay] error: {exc}', file=sys.stderr)
        code = 1
    finally:
        reader.close()
        executor.shutdown(timeout_sec=1.0)
        if spinner is not None:
            spinner.join(timeout=2.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _spin(executor: SingleThreadedExecutor) -> None:
    try:
        executor.spin()
    except Exception:  # noqa: BLE001 - the context shut down under the executor
        pass


if __name__ == '__main__':
    sys.exit(main())
