#!/usr/bin/env python3
"""Make the small babbling bag the tests use: `python scripts/make_bag_fixture.py [OUT]`.

The planar arm babbles in-process (`softarm_control.bags.babble_recording`), recording what the
graph would publish: motor_command, joint_states, camera/overhead/hand_px, camera_info,
pose, and a few low-resolution image_raw frames. Default OUT: test/data/babble_planar
(must not exist; delete it to regenerate).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from softarm_control.bags.babble_recording import record_babbling
from softarm_control.learning.sofm import MapDims, SensoryMotorMap
from softarm_control.params.sofm_controller import load_controller_config
from softarm_control.vision.observation import ProjectedObserver
from softarm_sim.arms import load_arm_config, make_arm

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('out', nargs='?', type=Path, default=ROOT / 'test/data/babble_planar')
    parser.add_argument('--steps', type=int, default=40)
    parser.add_argument('--frame-every', type=int, default=10, help='an image every N steps')
    parser.add_argument('--width', type=int, default=320)
    parser.add_argument('--height', type=int, default=240)
    parser.add_argument('--storage', choices=('sqlite3', 'mcap'), default='sqlite3')
    args = parser.parse_args()
    arm_cfg = load_arm_config('planar')
    arm_cfg.camera_width, arm_cfg.camera_height = args.width, args.height
    arm = make_arm('planar', arm_cfg)
    cfg = load_controller_config('planar')
    smap = SensoryMotorMap(cfg.map, MapDims('planar', 2 * len(arm.camera_names),
                                            len(arm.joint_names), arm.n_motors))
    result, counts = record_babbling(arm, smap, ProjectedObserver(0.5, seed=3), args.steps,
                                     np.random.default_rng(cfg.babble_seed), args.out,
                                     storage=args.storage, frame_every=args.frame_every)
    size = sum(p.stat().st_size for p in args.out.iterdir())
    print(f'{args.out}: {sum(counts.values())} messages {counts}, {size / 1e6:.2f} MB; '
          f'babbling updates {result.updates}, invisible {result.invisible}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
