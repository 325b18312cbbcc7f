"""The SoftArm's physics figures of docs/simulator.md, measured in one run.

    python -m softarm_control.bench.physics [--repeat-commands 10] [--previous 10]
                                            [--settle-commands 200] [--seed 0]

In-process MuJoCo (`softarm_sim.arms.make_arm`, each arm's defaults), simulated time only, so
the figures do not depend on the machine's load:
- hysteresis: per joint of the SoftArm, a motor ramp 0.2 -> 0.8 -> 0.2 in 7 settled steps,
  the others at 0.5; the angle on the way down minus on the way up at the centre (0.5), rad;
- repeatability: the same motor command reached from random previous commands; the hand's
  distance from its mean landing point (median and max over every command and previous one),
  mm, per arm, beside the arm's extent (largest side of the box of every settled hand);
- gravity: the SoftArm's shoulder pitch at 0.5 with the forearm stretched (elbow 0) against
  folded (elbow 1), rad;
- settling: random SoftArm commands until every joint is slower than the arm's
  settle_velocity for its settle_hold_s (`Arm.settle`), simulated s (median, max; how many of
  how many settled within the settle timeout).
Prints a table and one JSON line (`--json`).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from softarm_core.arms import ARMS
from softarm_sim.arms import make_arm

RAMP = np.linspace(0.2, 0.8, 7)


def hysteresis() -> list[float]:
    """(5,) down-minus-up angle at the ramp's centre per SoftArm joint, rad."""
    gaps = []
    for joint in range(5):
        arm = make_arm('softarm')
        base = np.full(5, 0.5)
        up, down = [], []
        for values, out in ((RAMP, up), (RAMP[::-1], down)):
            for v in values:
                base[joint] = v
                arm.apply_motor(base)
                arm.settle()
                out.append(arm.true_joint_angles()[joint])
        gaps.append(float(down[::-1][3] - up[3]))
        arm.close()
    return gaps


def repeatability(name: str, commands: int, previous: int, seed: int) -> dict[str, float]:
    """The hand's spread around its mean landing point for one command, mm."""
    arm = make_arm(name)
    rng = np.random.default_rng(seed)
    spread, hands = [], []
    for _ in range(commands):
        command = rng.uniform(size=arm.n_motors)
        landings = []
        for _ in range(previous):
            arm.apply_motor(rng.uniform(size=arm.n_motors))
            arm.settle()
            hands.append(arm.marker_positions()['hand'])
            arm.apply_motor(command)
            arm.settle()
            landings.append(arm.marker_positions()['hand'])
        landings = np.array(landings)
        spread.extend(np.linalg.norm(landings - landings.mean(axis=0), axis=1))
        hands.extend(landings)
    arm.close()
    extent = float(np.ptp(np.array(hands), axis=0).max())
    return {'median_mm': 1000 * float(np.median(spread)), 'max_mm': 1000 * float(np.max(spread)),
            'extent_m': extent}


def gravity_sag() -> float:
    """Shoulder pitch folded minus stretched, rad."""
    angles = []
    for elbow in (0.0, 1.0):
        arm = make_arm('softarm')
        v = np.full(5, 0.5)
        v[2] = elbow
        arm.apply_motor(v)
        arm.settle()
        angles.append(arm.true_joint_angles()[1])
        arm.close()
    return float(angles[1] - angles[0])


def settling(commands: int, seed: int) -> dict[str, float]:
    """Simulated seconds from a random command until `Arm.settle` says at rest."""
    arm = make_arm('softarm')
    rng = np.random.default_rng(seed)
    times, settled = [], 0
    for _ in range(commands):
        t0 = arm.time_ns
        arm.apply_motor(rng.uniform(size=arm.n_motors))
        settled += arm.settle()
        times.append((arm.time_ns - t0) / 1e9)
    cfg = arm.config
    arm.close()
    return {'median_s': float(np.median(times)), 'max_s': float(np.max(times)),
            'settled': settled, 'commands': commands, 'velocity': cfg.settle_velocity,
            'hold_s': cfg.settle_hold_s}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m softarm_control.bench.physics',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--repeat-commands', type=int, default=10)
    parser.add_argument('--previous', type=int, default=10)
    parser.add_argument('--settle-commands', type=int, default=200)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--json', action='store_true', help='also print the figures as JSON')
    args = parser.parse_args(argv)
    for key in ('repeat_commands', 'previous', 'settle_commands'):
        if getattr(args, key) < 1:
            parser.error(f'--{key.replace("_", "-")} must be at least 1')
    joints = ('yaw', 'shoulder pitch', 'elbow', 'wrist pitch', 'wrist roll')
    out = {'hysteresis_rad': hysteresis()}
    print('hysteresis at the ramp centre, rad: '
          + ', '.join(f'{g:.3f} ({j})' for g, j in zip(out['hysteresis_rad'], joints)))
    out['repeatability'] = {}
    for name in ARMS:
        r = out['repeatability'][name] = repeatability(name, args.repeat_commands, args.previous,
                                                       args.seed)
        print(f'{name}: same command from random previous ones: median {r["median_mm"]:.2f} mm, '
              f'max {r["max_mm"]:.2f} mm from the mean landing point (extent '
              f'{r["extent_m"]:.2f} m)')
    out['gravity_sag_rad'] = gravity_sag()
    print(f'gravity: shoulder pitch at 0.5, folded minus stretched forearm: '
          f'{out["gravity_sag_rad"]:.3f} rad')
    s = out['settling'] = settling(args.settle_commands, args.seed)
    print(f'settling ({s["velocity"]:g} rad/s for {s["hold_s"]:g} s): median {s["median_s"]:.2f} s, '
          f'max {s["max_s"]:.2f} s simulated ({s["settled"]} of {s["commands"]} settled)')
    if args.json:
        print(json.dumps(out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
