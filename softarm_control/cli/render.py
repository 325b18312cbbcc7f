"""`softarm render`: a PNG of every model from every camera, for a look at the scenes.

Each arm is posed by one motor command (default: a mid-range posture; `--seed N` draws a
random one), the target is placed at a reachable hand position (drawn with `--target-seed`)
so the target ring, hand and wrist markers are all in view, and every camera is rendered
headless to `<out>/<arm>_<camera>.png` (written to a temporary file, then renamed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from softarm_core.arms import ARMS
from softarm_core.atomic_write import atomic_path
from softarm_sim.arms import load_arm_config, make_arm, reachable_targets


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--out', type=Path, default=Path('renders'),
                        help='directory for the PNGs (created; default ./renders)')
    parser.add_argument('--arms', nargs='+', default=list(ARMS), choices=ARMS)
    parser.add_argument('--seed', type=int, default=None,
                        help='random posture from this seed (default: all motors at 0.65)')
    parser.add_argument('--target-seed', type=int, default=3)


def render_arm(name: str, out: Path, seed: int | None, target_seed: int) -> list[Path]:
    arm = make_arm(name, load_arm_config(name))
    scratch = make_arm(name, load_arm_config(name))
    target = reachable_targets(scratch, 1, np.random.default_rng(target_seed))[0]
    motor = np.full(arm.n_motors, 0.65) if seed is None \
        else np.random.default_rng(seed).uniform(0.1, 0.9, arm.n_motors)
    arm.apply_motor(motor)
    arm.settle()
    arm.place_target(target)
    paths = []
    for cam in arm.camera_names:
        rgb = arm.render(cam)
        path = out / f'{name}_{cam}.png'
        with atomic_path(path, suffix='.png') as tmp:
            if not cv2.imwrite(str(tmp), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
                raise OSError(f'could not write {path}')
        paths.append(path)
    arm.close()
    return paths


def run(args: argparse.Namespace) -> int:
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.arms:
        print(f'[render] {name} ...', file=sys.stderr, flush=True)
        for path in render_arm(name, args.out, args.seed, args.target_seed):
            print(path)
    return 0
