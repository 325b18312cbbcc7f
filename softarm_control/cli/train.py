"""`softarm train --bag FILE --arm ARM --out MAP.npz`: train the map offline from a babbling bag.

The samples come from the bag by the pairing rule of `babbling_pairs` (last settled
joint_states and hand pixels after each motor_command); the map is the arm's
`sofm_controller` map config (same lattice, schedules and seed as online), trained on the
samples in bag order with `SensoryMotorMap.train_step`, so the same data give the same map
online and offline.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from softarm_control.bags.storage import BagError, BagReader
from softarm_control.experiment.progress import Progress
from softarm_control.learning.pairing import (
    Event,
    JointEvent,
    MotorEvent,
    PairingReport,
    PairingRule,
    PixelEvent,
    pair_samples,
    train_on_samples,
)
from softarm_control.learning.sofm import MapDims, SensoryMotorMap
from softarm_control.params.sofm_controller import load_controller_config
from softarm_core.config import ConfigError
from softarm_msgs import convert, names
from softarm_msgs.errors import MessageError

MOTOR_TYPE = 'std_msgs/msg/Float64MultiArray'
JOINT_TYPE = 'sensor_msgs/msg/JointState'
PIXEL_TYPE = 'geometry_msgs/msg/PointStamped'
INFO_TYPE = 'sensor_msgs/msg/CameraInfo'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--bag', required=True, help='babbling bag (rosbag2 folder or file)')
    parser.add_argument('--arm', required=True, help='planar, limb3d, softarm or hardware')
    parser.add_argument('--out', required=True, type=Path, help='map file to write (.npz)')
    parser.add_argument('--config', type=Path, help='parameter file (default config/<arm>.yaml)')
    parser.add_argument('--cameras', nargs='+', help='order of r (default: the config\'s)')
    parser.add_argument('--settle-velocity', type=float,
                        help='rad/s, settled below (default: the config\'s settle_velocity)')
    parser.add_argument('--unsettled', choices=('use', 'skip'), default='use',
                        help='steps that never settled: learn from them anyway, or skip')
    parser.add_argument('--seed', type=int,
                        help='initial weights (default: the config\'s map.seed)')


def bag_events(reader: BagReader, cameras: Sequence[str]) -> Iterator[Event]:
    """The bag's babbling messages as pairing events; MessageError names the topic."""
    pixel_topics = {names.pixel_point(c, 'hand'): c for c in cameras}
    joint_names: list[str] | None = None
    n_motors: int | None = None
    topics = [names.MOTOR_COMMAND, names.JOINT_STATES, *pixel_topics]
    for msg in reader.messages(topics):
        decoded = reader.decode(msg)
        try:
            if msg.topic == names.MOTOR_COMMAND:
                if n_motors is None:
                    n_motors = len(decoded.data)
                yield MotorEvent(msg.timestamp_ns, convert.motor_from_msg(decoded, n_motors))
            elif msg.topic == names.JOINT_STATES:
                if joint_names is None:
                    joint_names = list(decoded.name)
                pos, vel = convert.joint_state_from_msg(decoded, joint_names)
                yield JointEvent(msg.timestamp_ns, pos, vel)
            else:
                uv, _stamp = convert.pixel_from_msg(decoded)
                yield PixelEvent(msg.timestamp_ns, pixel_topics[msg.topic], uv)
        except MessageError as exc:
            raise BagError(f'{reader.path}: bad message on {msg.topic!r} at '
                           f't={msg.timestamp_ns} ns: {exc}') from None


def camera_sizes(reader: BagReader, cameras: Sequence[str]) -> list[tuple[int, int]]:
    """(width, height) per camera from its first camera_info in the bag."""
    sizes = []
    for cam in cameras:
        topic = names.camera_info(cam)
        msg = next(reader.messages([topic]), None)
        if msg is None:
            raise BagError(f'{reader.path}: topic {topic!r} has no message')
        try:
            _k, _d, w, h = convert.camera_info_from_msg(reader.decode(msg))
        except MessageError as exc:
            raise BagError(f'{reader.path}: bad message on {topic!r}: {exc}') from None
        sizes.append((w, h))
    return sizes


def train_from_bag(bag: str | Path, arm: str, *, config_path: Path | None = None,
                   cameras: Sequence[str] | None = None, rule: PairingRule | None = None,
                   seed: int | None = None, progress: bool = True
                   ) -> tuple[SensoryMotorMap, PairingReport]:
    """The map of `arm` trained on the babbling in `bag` (see the module docstring)."""
    cfg = load_controller_config(arm, config_path)
    cams = list(cameras) if cameras else list(cfg.cameras)
    rule = rule or PairingRule(settle_velocity=cfg.settle_velocity)
    if seed is not None:
        cfg.map.seed = seed
    with BagReader(bag, recover=True) as reader:
        if reader.recovered:
            print(f'{bag}: an interrupted recording, reindexed first (softarm bag-reindex)',
                  file=sys.stderr)
        reader.require([names.MOTOR_COMMAND], MOTOR_TYPE)
        reader.require([names.JOINT_STATES], JOINT_TYPE)
        reader.require([names.pixel_point(c, 'hand') for c in cams], PIXEL_TYPE)
        reader.require([names.camera_info(c) for c in cams], INFO_TYPE)
        sizes = camera_sizes(reader, cams)
        samples, report = pair_samples(bag_events(reader, cams), cams, sizes, rule)
    if not samples:
        raise BagError(f'{bag}: no babbling sample in the bag ({report.summary()})')
    dims = MapDims(arm=arm, n_visual=2 * len(cams), n_joints=len(samples[0].theta),
                   n_motors=len(samples[0].u))
    smap = SensoryMotorMap(cfg.map, dims)
    bar = Progress(len(samples), 'training', enabled=progress)
    for i in range(0, len(samples), 100):
        train_on_samples(smap, samples[i:i + 100])
        bar.update(min(i + 100, len(samples)))
    bar.close(report.summary())
    return smap, report


def run(args: argparse.Namespace) -> int:
    started = time.monotonic()
    try:
        rule = None
        if args.settle_velocity is not None or args.unsettled != 'use':
            cfg = load_controller_config(args.arm, args.config)
            rule = PairingRule(settle_velocity=args.settle_velocity or cfg.settle_velocity,
                               unsettled=args.unsettled)
        smap, report = train_from_bag(args.bag, args.arm, config_path=args.config,
                                      cameras=args.cameras, rule=rule, seed=args.seed)
        path = smap.save(args.out)
    except (BagError, ConfigError, FileNotFoundError, ValueError) as exc:
        print(f'softarm train: error: {exc}', file=sys.stderr)
        return 1
    print(f'softarm train: {report.summary()}; map {smap.shape} trained in '
          f'{time.monotonic() - started:.1f} s -> {path}', file=sys.stderr)
    return 0
