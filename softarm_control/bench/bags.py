"""Bag benchmark: `python -m softarm_control.bench.bags [--messages N] [--images K]`.

Prints, for a synthetic bag of N joint_states and K camera frames (sqlite3 and mcap):
- write throughput of `BagWriter` and of the crash-safe `RecordingWriter` (msg/s; it makes
  the open file durable every second),
- read + schedule throughput of `Player` at rate 0 with a no-op publisher (msg/s),
- replay throughput of the real `bag_replay --rate 0` process over DDS (msg/s, its own
  count), once with no subscriber and once with a subscriber (a `GraphProbe` in this
  process), and how many messages that subscriber got;
- the wall-clock timing of a real `bag_replay` at rate 1 (3 s of joint_states at 100 Hz):
  each message's receive time at a subscriber against its bag time, up to a constant
  offset (p50 / p95 / max ms). Figures only: the shared machine makes them noisy, so no test
  asserts them (the player's schedule is tested on a fake clock).
Everything is measured side by side in one run (the machines are noisy).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from softarm_control.bags.playback import Player, PlayOptions
from softarm_control.bags.storage import (
    BagReader,
    BagWriter,
    RecordingWriter,
    offered_qos,
    to_cdr,
)
from softarm_msgs import convert, names

CAM = 'bench'
_SUMMARY = re.compile(r'\[bag_replay\] (\d+) messages in ([\d.]+) s \((\d+) msg/s\)')


def synthetic_messages(n_joint: int, n_images: int, size: tuple[int, int]):
    """(topic, msgtype, stamp_ns, cdr) at 100 Hz joint_states, images evenly spread."""
    js = [(names.JOINT_STATES, 'sensor_msgs/msg/JointState', i * 10_000_000,
           to_cdr(convert.joint_state_to_msg(['a', 'b', 'c'], [i, 0.1, 0.2], [0, 0, 0],
                                             i * 10_000_000)))
          for i in range(n_joint)]
    rng = np.random.default_rng(0)
    w, h = size
    every = max(1, n_joint // max(n_images, 1))
    images = [(names.image_raw(CAM), 'sensor_msgs/msg/Image', i * every * 10_000_000 + 1,
               to_cdr(convert.image_to_msg(rng.integers(0, 255, (h, w, 3), dtype=np.uint8),
                                           i * every * 10_000_000 + 1, 'bench_optical')))
              for i in range(n_images)]
    return sorted(js + images, key=lambda m: m[2])


def write_bag(writer, messages) -> float:
    qos = [offered_qos(10, True, False)]
    for topic, msgtype in sorted({(m[0], m[1]) for m in messages}):
        writer.add_topic(topic, msgtype, qos)
    start = time.perf_counter()
    for topic, _msgtype, stamp, data in messages:
        writer.write(topic, stamp, data)
    writer.close()
    return time.perf_counter() - start


def player_rate(bag: Path) -> tuple[int, float]:
    with BagReader(bag) as reader:
        stats = Player(reader, PlayOptions(rate=0.0)).run(lambda topic, data: None)
    return stats.messages, stats.rate_hz


def replay_process(bag: Path, env: dict[str, str], subscriber: bool) -> tuple[str, int | None]:
    """bag_replay --rate 0; with `subscriber`, a probe counts joint_states it receives."""
    received = None
    probe = None
    count = [0]
    if subscriber:
        from sensor_msgs.msg import JointState

        from softarm_control.ros.graph_probe import GraphProbe  # rclpy: only when needed
        from softarm_control.ros.runtime import qos_profile
        from softarm_msgs.qos import QosSpec
        probe = GraphProbe(int(env['ROS_DOMAIN_ID']), name='bench_subscriber')
        lock = threading.Lock()

        def on_msg(_msg: object) -> None:
            with lock:
                count[0] += 1

        probe.node.create_subscription(JointState, names.JOINT_STATES, on_msg,
                                       qos_profile(QosSpec(depth=1000)), raw=True)
    args = ['bag_replay', str(bag), '--rate', '0', '--topics', names.JOINT_STATES,
            names.image_raw(CAM)]
    if subscriber:
        args += ['--wait-for-subscribers', '10']
    proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=600)
    if probe is not None:
        time.sleep(1.0)
        received = count[0]
        probe.close()
    match = _SUMMARY.search(proc.stderr)
    line = match.group(0) if match else f'bag_replay failed: {proc.stderr.strip()[-300:]}'
    return line, received


def replay_timing(tmp: Path, storage: str, env: dict[str, str], n: int = 300) -> str:
    """bag_replay at rate 1 of n joint_states at 100 Hz, timed at a subscriber (see above)."""
    from sensor_msgs.msg import JointState

    from softarm_control.ros.graph_probe import GraphProbe  # rclpy: only when needed
    from softarm_control.ros.runtime import qos_profile
    from softarm_msgs.qos import QosSpec
    bag = tmp / f'timing_{storage}'
    write_bag(BagWriter(bag, storage), synthetic_messages(n, 0, (1, 1)))
    probe = GraphProbe(int(env['ROS_DOMAIN_ID']), name='bench_timing')
    received: list[int] = []
    try:
        probe.node.create_subscription(
            JointState, names.JOINT_STATES, lambda _d, info: received.append(info['received_timestamp']),
            qos_profile(QosSpec(depth=1000)), raw=True)
        proc = subprocess.run(['bag_replay', str(bag), '--wait-for-subscribers', '10', '--delay',
                               '1'], env=env, capture_output=True, text=True, timeout=120)
        time.sleep(0.5)
    finally:
        probe.close()
    if len(received) != n:
        return f'{len(received)}/{n} received ({proc.stderr.strip()[-200:]})'
    got = np.array(received) / 1e9
    want = np.arange(n) * 0.01                      # bag times of synthetic_messages
    d = (got - got[0]) - want
    err_ms = np.abs(d - np.median(d)) * 1e3
    match = _SUMMARY.search(proc.stderr)
    lateness = proc.stderr.strip().splitlines()[-1] if match else ''
    return (f'receive time vs bag time: p50 {np.percentile(err_ms, 50):.2f} ms, p95 '
            f'{np.percentile(err_ms, 95):.2f} ms, max {err_ms.max():.2f} ms ({lateness})')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--messages', type=int, default=20000, help='joint_states messages')
    parser.add_argument('--images', type=int, default=100, help='camera frames')
    parser.add_argument('--size', type=int, nargs=2, default=[320, 240], metavar=('W', 'H'))
    args = parser.parse_args(argv)
    messages = synthetic_messages(args.messages, args.images, tuple(args.size))
    total = len(messages)
    mb = sum(len(m[3]) for m in messages) / 1e6
    print(f'synthetic bag: {args.messages} joint_states + {args.images} images '
          f'{args.size[0]}x{args.size[1]} = {total} messages, {mb:.1f} MB of CDR')
    env = {**os.environ, 'ROS_DOMAIN_ID': str(150 + os.getpid() % 50),
           'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    with tempfile.TemporaryDirectory() as tmp:
        for storage in ('sqlite3', 'mcap'):
            bag = Path(tmp) / f'bag_{storage}'
            t_write = write_bag(BagWriter(bag, storage), messages)
            t_seg = write_bag(RecordingWriter(Path(tmp) / f'rec_{storage}', storage), messages)
            n, rate = player_rate(bag)
            print(f'[{storage}] write: BagWriter {total / t_write:9.0f} msg/s, '
                  f'RecordingWriter {total / t_seg:9.0f} msg/s')
            print(f'[{storage}] Player read+schedule, rate 0, no-op publish: {rate:9.0f} msg/s '
                  f'({n} messages)')
            line, _ = replay_process(bag, env, subscriber=False)
            print(f'[{storage}] bag_replay --rate 0, no subscriber:   {line}')
            line, got = replay_process(bag, env, subscriber=True)
            print(f'[{storage}] bag_replay --rate 0, one subscriber:  {line}; the subscriber '
                  f'got {got}/{args.messages} joint_states')
            print(f'[{storage}] bag_replay --rate 1, timing: {replay_timing(Path(tmp), storage, env)}')
            sys.stdout.flush()
    return 0


if __name__ == '__main__':
    sys.exit(main())
