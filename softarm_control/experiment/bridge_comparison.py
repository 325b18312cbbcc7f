"""SOFM babbling and reaching on the SoftArm: direct simulator vs servo bridge + emulated drive.

One run, same seed, same sizes, same map configuration: the `basic` stage of
`softarm experiment` once on the simulated arm itself, once on a `BridgedArm` (the same
simulator behind the emulated drive, reached through ServoBridge over a pseudo-terminal).
Prints both reach errors (% of workspace extent, from ground truth) and the link counters.

    python -m softarm_control.experiment.bridge_comparison --steps 500 --targets 30 --seed 1 \
        --speed-factor 10 --json results/bridge_comparison.json
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import time
from collections import Counter
from pathlib import Path

from softarm_control.cli import experiment as experiment_cli
from softarm_control.drive.bridged_arm import BridgedArm, BridgedArmConfig
from softarm_control.params.servo_bridge import ServoBridgeConfig
from softarm_core.config import from_params, load_node_params
from softarm_core.drive_calibration import load_calibration, resolve_calibration_path
from softarm_core.paths import arm_config

KEYS = ('mean_error_pct', 'median_error_pct', 'p95_error_pct', 'workspace_extent_m',
        'updates', 'unsettled_steps', 'unseen_targets', 'wall_s')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m softarm_control.experiment.bridge_comparison',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=500)
    parser.add_argument('--targets', type=int, default=30)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--lattice', default=None, help='e.g. 10x10 (default: config)')
    parser.add_argument('--speed-factor', type=float, default=10.0,
                        help='emulated drive: simulated seconds per wall second')
    parser.add_argument('--json', type=Path, default=None)
    ours = parser.parse_args(argv)
    exp_parser = argparse.ArgumentParser()
    experiment_cli.add_arguments(exp_parser)
    exp_argv = ['--arm', 'softarm', '--steps', str(ours.steps), '--targets', str(ours.targets),
                '--seed', str(ours.seed)] + (['--lattice', ours.lattice] if ours.lattice else [])
    args = exp_parser.parse_args(exp_argv)

    results = {}
    ctx = experiment_cli.make_context(args)
    start = time.monotonic()
    results['direct'] = {**experiment_cli.stage_basic(args, ctx),
                         'wall_s': time.monotonic() - start}

    ctx = experiment_cli.make_context(args)     # fresh streams: the same seeds again
    hw = arm_config('hardware')
    bridge_cfg = from_params(ServoBridgeConfig, load_node_params(hw, 'servo_bridge'))
    cal = load_calibration(resolve_calibration_path(bridge_cfg.calibration_file))
    arm = BridgedArm(ctx.arm, cal, bridge_cfg, BridgedArmConfig(speed_factor=ours.speed_factor))
    try:
        ctx.arm = arm
        start = time.monotonic()
        results['bridge'] = {**experiment_cli.stage_basic(args, ctx),
                             'wall_s': time.monotonic() - start}
    finally:
        arm.close()
    diag = arm.bridge.diagnostic(time.monotonic()).values
    link = {k: diag[k] for k in ('commands_sent', 'commands_rejected', 'watchdog_trips',
                                 'encoder_frames', 'parser_crc_errors', 'stalls', 'disconnects')}
    link['emulator'] = arm.emulator.stats_dict()
    # What went wrong on the link, by kind (numbers stripped so that repeats group).
    kinds = Counter(f'{e.level}: ' + re.sub(r'[0-9.]+', '#', e.text)[:90]
                    for e in arm.events if e.level != 'info')
    link['events'] = dict(kinds.most_common())

    print(f'SoftArm, {ours.steps} babbling steps, {ours.targets} targets, seed {ours.seed}, '
          f'bridge at speed factor {ours.speed_factor:g}')
    print(f'{"":<20}{"direct":>12}{"bridge":>12}')
    for key in KEYS:
        d, b = results['direct'].get(key), results['bridge'].get(key)
        fmt = (lambda v: f'{v:12.4g}') if isinstance(d, float) else (lambda v: f'{v!s:>12}')
        print(f'{key:<20}{fmt(d)}{fmt(b)}')
    print('link:', json.dumps({k: v for k, v in link.items() if k not in ('emulator', 'events')}))
    print('emulator physics overruns (fell > 0.1 s behind real time):',
          link['emulator']['physics_overruns'])
    for text, n in link['events'].items():
        print(f'  {n:5d} x {text}')
    if ours.json:
        experiment_cli._write_json(ours.json, {  # noqa: SLF001 - the same atomic writer
            'steps': ours.steps, 'targets': ours.targets, 'seed': ours.seed,
            'speed_factor': ours.speed_factor, **results, 'link': link})
    return 0


if __name__ == '__main__':
    sys.exit(main())
