"""`softarm emulate-drive --link PATH`: an emulated servo drive on a pty, backed by MuJoCo.

Start the bridge on the same path (`servo_bridge --ros-args -p port:=PATH`) and the pair
stands in for `softarm_sim` in the graph. Faults on request: `--drop-rate`, `--corrupt-rate`
from the start; SIGUSR1 hangs the line up for `--hangup-for` s, SIGUSR2 stalls the drive
for `--stall-for` s (`kill -USR1 <pid>`). `--record FILE` appends every command the drive
received as a JSON line; `--stats FILE` is rewritten (atomically) every second and at exit.
`--scene FILE` shares the arm's exact state (`softarm_sim.emulated_camera`) for the
emulated cameras (`camera` node, `source:=emulated scene_file:=FILE`) and the emulated
experiment's ground truth.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np

from softarm_core.drive_calibration import (
    CalibrationError,
    load_calibration,
    resolve_calibration_path,
)
from softarm_sim.drive_emulator import DriveEmulator, EmulatorConfig
from softarm_sim.emulated_camera import SceneWriter


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--link', required=True, type=Path,
                        help='path of the symlink to the pty slave (the "serial port")')
    parser.add_argument('--arm', default='softarm', help='simulated arm (default softarm)')
    parser.add_argument('--calibration', default='drive_calibration.yaml',
                        help='drive calibration (relative: in the package config/)')
    parser.add_argument('--rate', type=float, default=100.0, help='encoder reports per s')
    parser.add_argument('--speed-factor', type=float, default=1.0,
                        help='simulated seconds per wall second')
    parser.add_argument('--host-timeout', type=float, default=1.0,
                        help='drive-side vent when the host is silent this long (0 = off)')
    parser.add_argument('--drop-rate', type=float, default=0.0, help='per outgoing byte')
    parser.add_argument('--corrupt-rate', type=float, default=0.0,
                        help='per outgoing encoder frame (bad CRC)')
    parser.add_argument('--hangup-for', type=float, default=1.0, help='SIGUSR1: hang up s')
    parser.add_argument('--stall-for', type=float, default=1.0, help='SIGUSR2: stall s')
    parser.add_argument('--seed', type=int, default=0, help='fault-injection seed')
    parser.add_argument('--record', type=Path, help='append received commands (JSON lines)')
    parser.add_argument('--stats', type=Path, help='write emulator counters (JSON)')
    parser.add_argument('--scene', type=Path,
                        help="share the arm's state here for emulated cameras "
                             '(camera node source:=emulated scene_file:=PATH)')
    parser.add_argument('--hide-target', action='store_true',
                        help="no target marker in the scene (it is put below the floor)")
    parser.add_argument('--scene-rate', type=float, default=100.0,
                        help='scene file rewrites per wall second')


def _write_stats(path: Path, stats: dict) -> None:
    tmp = path.with_name(f'.{path.name}.tmp')
    tmp.write_text(json.dumps(stats))
    os.replace(tmp, path)


def run(args: argparse.Namespace) -> int:
    from softarm_core.arms import pressure_driven
    from softarm_sim.arms import load_arm_config, make_arm
    try:
        cal = load_calibration(resolve_calibration_path(args.calibration))
        cfg = EmulatorConfig(report_hz=args.rate, speed_factor=args.speed_factor,
                             host_timeout_s=args.host_timeout, drop_rate=args.drop_rate,
                             corrupt_rate=args.corrupt_rate, seed=args.seed)
        cfg.validate()
        arm = make_arm(args.arm, load_arm_config(args.arm))
        if not pressure_driven(args.arm):
            raise ValueError(f'arm {args.arm!r} has position servos; the drive emulates '
                             'pressure valves (use --arm softarm)')
        if args.hide_target:   # a rig without a physical marker: out of every camera's view
            arm.place_target(np.array([0.0, 0.0, -10.0]))
        scene = SceneWriter(args.scene, args.scene_rate) if args.scene else None
        emulator = DriveEmulator(arm, cal, args.link, cfg, record=args.record, scene=scene)
    except (CalibrationError, ValueError, FileNotFoundError) as exc:
        print(f'emulate-drive: error: {exc}', file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGUSR1, lambda *_: emulator.hang_up(args.hangup_for))
    signal.signal(signal.SIGUSR2, lambda *_: emulator.stall(args.stall_for))
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        emulator.open()
    except OSError as exc:
        print(f'emulate-drive: error: cannot create the link {args.link}: {exc}', file=sys.stderr)
        return 2
    print(f'emulate-drive: {args.arm} drive on {emulator.slave_name}, link {args.link}, '
          f'{cfg.report_hz:g} Hz (pid {os.getpid()})', file=sys.stderr, flush=True)
    next_stats = 0.0
    try:
        while not stop.is_set():
            emulator.poll(emulator.wait_s())
            if args.stats and time.monotonic() >= next_stats:
                _write_stats(args.stats, emulator.stats_dict())
                next_stats = time.monotonic() + 1.0
    finally:
        emulator.shutdown()
        stats = emulator.stats_dict()
        if args.stats:
            _write_stats(args.stats, stats)
        print(f'emulate-drive: stopped; {json.dumps(stats)}', file=sys.stderr, flush=True)
    return 0
