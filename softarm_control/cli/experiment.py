"""`softarm experiment`: the paper's experiments in-process (no ROS), scored from ground truth.

Stage `basic` (paper eq. 1-4): babble `--steps` random movements to train the map, then reach
`--targets` test targets with it (`--map basic`: V of the winner; `--map llm`: plus the local
Jacobian, then `--corrections K` visually guided fine movements). Other stages register in
STAGES (name -> function(args, Context) -> result dict).

    softarm experiment --arm planar --steps 3000 --targets 100 --seed 1 --map llm --corrections 3
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from softarm_control.experiment.scoring import (
    make_test_targets,
    prototype_consistency_px,
    score_reaches,
    seed_streams,
    workspace_extent,
)
from softarm_control.learning.babbling import BabbleResult, babble
from softarm_control.learning.reaching import reach_with_map
from softarm_control.learning.sofm import MapDims, MapFileError, SensoryMotorMap
from softarm_control.params.sofm_controller import SofmControllerConfig, load_controller_config
from softarm_control.vision.observation import VISION_MODES, Observer, visual_dims
from softarm_control.vision.observers import make_observer
from softarm_core import atomic_write
from softarm_core.arm_api import Arm
from softarm_core.arms import ARMS
from softarm_core.config import ConfigError


@dataclass
class Context:
    """What every stage gets: the arm under control, a scratch arm for targets, the vision,
    the controller config (after command-line overrides) and the seeded random streams."""

    arm: Arm
    scratch_arm: Arm
    observer: Observer
    config: SofmControllerConfig
    rngs: dict[str, np.random.Generator]
    progress: bool


def configured_reach(ctx: Context, smap: SensoryMotorMap,
                     corrections: int) -> Callable[[np.ndarray], object]:
    """reach(r_target) with `smap` and K corrections, with the tolerance and keep_best of the
    controller config, as the node reaches (for `score_reaches`)."""
    cfg = ctx.config
    return lambda r: reach_with_map(ctx.arm, smap, ctx.observer, r, corrections,
                                    cfg.correction_tolerance, cfg.correction_keep_best,
                                    secant=cfg.correction_secant)


def train_map(args: argparse.Namespace, ctx: Context) -> tuple[SensoryMotorMap, BabbleResult]:
    """Babble `args.steps` movements on ctx.arm into a fresh map."""
    map_cfg = dataclasses.replace(ctx.config.map, steps=args.steps)
    arm = ctx.arm
    dims = MapDims(arm.name, visual_dims(arm), len(arm.joint_names), arm.n_motors)
    smap = SensoryMotorMap(map_cfg, dims)
    arm.reset()
    result = babble(arm, smap, ctx.observer, args.steps, ctx.rngs['babble'],
                    progress=ctx.progress)
    return smap, result


def stage_basic(args: argparse.Namespace, ctx: Context) -> dict[str, Any]:
    targets = make_test_targets(ctx.scratch_arm, args.targets, ctx.rngs['targets'])
    smap, babbled = train_map(args, ctx)
    if args.save_map:
        smap.save(args.save_map)
    extent = workspace_extent(babbled.hand_positions)
    scores = score_reaches(
        ctx.arm, ctx.observer, targets, extent,
        configured_reach(ctx, smap, args.corrections),
        progress=ctx.progress, label=f'reaching {ctx.arm.name}')
    result = {**scores.summary.as_dict(), **_babble_fields(babbled, extent, smap),
              'unseen_targets': scores.unseen_targets}
    if args.plot:
        result['plot'] = str(plot_map(args.plot, ctx.arm, smap, babbled.hand_positions, targets))
    if args.consistency:
        sizes = [(cam.width, cam.height) for cam in map(ctx.arm.camera, ctx.arm.camera_names)]
        px = prototype_consistency_px(ctx.arm, smap, ctx.observer, sizes)
        result['prototype_consistency_px_mean'] = float(np.nanmean(px))
        result['prototype_consistency_px_median'] = float(np.nanmedian(px))
    return result


def plot_map(path: Path, arm: Arm, smap: SensoryMotorMap, hands: np.ndarray,
             targets: np.ndarray) -> Path:
    """PNG of the trained lattice in the first camera (neurons' w^r), babbling hands, targets."""
    from softarm_control.experiment.plots import plot_lattice
    cam = arm.camera(arm.camera_names[0])
    size = np.array([cam.width, cam.height], dtype=np.float64)
    return plot_lattice(Path(path), smap.weights[:, :2] * size, smap.shape,
                        hands_px=cam.project(hands)[0], targets_px=cam.project(targets)[0],
                        image_size=(cam.width, cam.height),
                        title=f'{arm.name}: {smap.n_neurons}-neuron map, camera {cam.name}')


def _babble_fields(babbled: BabbleResult, extent: float, smap: SensoryMotorMap) -> dict[str, Any]:
    return {'workspace_extent_m': extent, 'steps': len(babbled.motors),
            'updates': babbled.updates, 'invisible_steps': babbled.invisible,
            'unsettled_steps': babbled.unsettled, 'neurons': smap.n_neurons,
            'lattice': list(smap.shape)}


#: stage name -> function(args, ctx) -> result fields. Other stages add themselves here.
STAGES: dict[str, Callable[[argparse.Namespace, Context], dict[str, Any]]] = {
    'basic': stage_basic,
}


#: stages kept in their own modules: name -> module defining add_arguments(parser) (its own
#: options) and run_stage(args, ctx) -> result fields; imported when the parser is built.
STAGE_MODULES: dict[str, str] = {
    'cerebellar': 'softarm_control.experiment.cerebellar',
}


def _register_stage_modules(parser: argparse.ArgumentParser) -> None:
    import importlib
    for name, module_name in STAGE_MODULES.items():
        module = importlib.import_module(module_name)
        module.add_arguments(parser)
        STAGES[name] = module.run_stage


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _register_stage_modules(parser)
    parser.add_argument('--arm', choices=ARMS, default='planar')
    parser.add_argument('--stage', choices=sorted(STAGES), default='basic')
    parser.add_argument('--steps', type=int, default=3000, help='babbling steps')
    parser.add_argument('--targets', type=int, default=100, help='test targets')
    parser.add_argument('--seed', type=int, default=1,
                        help='experiment seed (babbling, targets, noise: disjoint streams)')
    parser.add_argument('--map', choices=('basic', 'llm'), default='basic',
                        help='basic: V of the winner; llm: plus local Jacobians')
    parser.add_argument('--corrections', type=int, default=0,
                        help='visually guided fine movements after the coarse one (llm only)')
    parser.add_argument('--keep-best', action=argparse.BooleanOptionalAction, default=None,
                        help='view the K-th correction too and go back to the command seen '
                             'closest to the target (default: correction_keep_best of the '
                             'config)')
    parser.add_argument('--secant', action=argparse.BooleanOptionalAction, default=None,
                        help='one A per reach, refined by each viewed correction (Broyden) '
                             '(default: correction_secant of the config)')
    parser.add_argument('--vision', choices=VISION_MODES, default='projected')
    parser.add_argument('--pixel-noise', type=float, default=0.5,
                        help='std of pixel noise of the projected vision, px')
    parser.add_argument('--lattice', type=str, default=None,
                        help='lattice shape, e.g. 20x20 or 8x8x6 (default: from config)')
    parser.add_argument('--theta-weight', type=float, default=None,
                        help='scale of Theta in the map input (default: from config)')
    parser.add_argument('--config', type=Path, default=None,
                        help='parameter file (default: config/<arm>.yaml)')
    parser.add_argument('--json', type=Path, default=None, help='write the results here')
    parser.add_argument('--save-map', type=Path, default=None, help='save the trained map')
    parser.add_argument('--plot', type=Path, default=None,
                        help='PNG of the trained lattice in the first camera')
    parser.add_argument('--consistency', action='store_true',
                        help='also drive the arm to every V_j and report the pixel distance '
                             'of the hand to w_j^r (the redundancy diagnostic)')
    parser.add_argument('--quiet', action='store_true', help='no progress bars')


def _overridden_config(args: argparse.Namespace) -> SofmControllerConfig:
    cfg = load_controller_config(args.arm, args.config)
    changes: dict[str, Any] = {'llm': args.map == 'llm'}
    if args.lattice is not None:
        try:
            changes['lattice'] = [int(n) for n in args.lattice.lower().split('x')]
        except ValueError:
            raise ConfigError(f'--lattice: {args.lattice!r} is not like 20x20') from None
    if args.theta_weight is not None:
        changes['theta_weight'] = args.theta_weight
    map_cfg = dataclasses.replace(cfg.map, **changes)
    map_cfg.validate()
    cfg = dataclasses.replace(cfg, map=map_cfg)
    if args.keep_best is not None:
        cfg = dataclasses.replace(cfg, correction_keep_best=args.keep_best)
    if args.secant is not None:
        cfg = dataclasses.replace(cfg, correction_secant=args.secant)
    return cfg


def _check_args(args: argparse.Namespace) -> None:
    if args.steps < 1 or args.targets < 1:
        raise ConfigError('--steps and --targets must be >= 1')
    if args.corrections < 0:
        raise ConfigError('--corrections must be >= 0')
    if args.corrections > 0 and args.map != 'llm':
        raise ConfigError('--corrections need local Jacobians: use --map llm')
    if args.pixel_noise < 0:
        raise ConfigError('--pixel-noise must be >= 0')


def make_context(args: argparse.Namespace) -> Context:
    from softarm_sim.arms import load_arm_config, make_arm
    cfg = _overridden_config(args)
    arm_cfg = load_arm_config(args.arm, args.config)
    rngs = seed_streams(args.seed)
    noise_seed = int(rngs['pixel_noise'].integers(2**63))
    try:
        observer = make_observer(args.vision, pixel_noise_px=args.pixel_noise, seed=noise_seed)
    except ValueError as exc:
        raise ConfigError(f'--vision {args.vision}: {exc}') from None
    cfg = dataclasses.replace(cfg, map=dataclasses.replace(
        cfg.map, seed=int(rngs['map_init'].integers(2**31))))
    return Context(arm=make_arm(args.arm, arm_cfg), scratch_arm=make_arm(args.arm, arm_cfg),
                   observer=observer,
                   config=cfg, rngs=rngs, progress=not args.quiet)


def format_table(result: dict[str, Any]) -> str:
    rows = [(k, f'{v:.4g}' if isinstance(v, float) else str(v)) for k, v in result.items()
            if not isinstance(v, dict)]
    width = max(len(k) for k, _ in rows)
    return '\n'.join(f'{k:<{width}}  {v}' for k, v in rows)


def _write_json(path: Path, data: dict[str, Any]) -> None:
    atomic_write.write_text(path, json.dumps(data, indent=2) + '\n')


def run(args: argparse.Namespace) -> int:
    try:
        _check_args(args)
        ctx = make_context(args)
        start = time.monotonic()
        result = STAGES[args.stage](args, ctx)
    except (ConfigError, MapFileError, FileNotFoundError) as exc:
        print(f'softarm experiment: error: {exc}', file=sys.stderr)
        return 2
    result = {'arm': args.arm, 'stage': args.stage, 'map': args.map,
              'corrections': args.corrections,
              'keep_best': ctx.config.correction_keep_best,
              'secant': ctx.config.correction_secant, 'vision': args.vision,
              'seed': args.seed,
              **result, 'wall_s': time.monotonic() - start,
              'map_config': dataclasses.asdict(ctx.config.map)}
    print(format_table(result))
    if args.json:
        _write_json(args.json, result)
    return 0
