"""`softarm experiment --stage cerebellar`: the paper's improved experiment, in-process.

Babble the map (the `basic` stage's `train_map`, same seeds and scoring), then for every test
target: the map's movement, then practice (eq. 5-12) until delta <= delta-hat or
`--max-iterations` movements; then continued practice of the same targets to
`--final-delta-hat` (the paper's "final error ~0.3 %"), and one replay of every stored task
(a stored task must be reached on its first try). Every variant in `--variant all` runs on
the same map and the same targets, with the same cerebellar seed. `--ablation` adds, for
each, the same run with one part of the rule taken out (phi_c fixed, so gamma plays no part;
kappa the other way, fixed or adaptive; no task memory), to say what each part contributes.

Practice is the `cerebellar_corrector` node's own `learning.practice.PracticeLoop`, driven by a
`SimulatedGraph` on the simulated clock at the rates the node gets with the simulator
(joint_states, camera frames, its control rate; `graph_rates`).

Printed per variant (and written to `--json`): success rate within `--max-iterations` by
ground truth (`success_rate`: the share of all targets whose true error, |hand - target| /
workspace extent in m, ends within delta-hat; a target not seen or not scored counts as
failed), beside the practice's own verdict (`observed_success_rate`: psi = 1) and the share
that succeeded at 0 iterations (`success_at_0_iterations`: the map alone was within
delta-hat by ground truth and the practice did not move); practice iterations (median, p90,
over the targets that succeeded by ground truth), final error (mean, median, p95) in % of the
workspace from ground truth, after the first phase and after continued practice (whose
success is also by ground truth, against `--final-delta-hat`), and the replay rate.

    softarm experiment --arm planar --stage cerebellar --variant all --delta-hat 0.01 \\
        --max-iterations 100 --steps 3000 --targets 100 --seed 1 --json out.json
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from softarm_control.experiment.progress import Progress
from softarm_control.experiment.scoring import error_pct, make_test_targets, workspace_extent
from softarm_control.learning.cerebellum import VARIANT_NAMES, Cerebellum, CerebellumConfig
from softarm_control.learning.movement import ServoPostureCommand, move_to
from softarm_control.learning.practice import (
    GraphRates,
    PracticeLoop,
    PracticeOutcome,
    SimulatedGraph,
)
from softarm_control.learning.sofm import SensoryMotorMap
from softarm_control.learning.wrist_geometry import WristGeometry
from softarm_control.params.cerebellar_corrector import (
    CerebellarCorrectorConfig,
    load_corrector_config,
)
from softarm_control.params.sim import NODE_NAME as SIM_NODE
from softarm_control.params.sim import SimConfig
from softarm_control.vision.observation import Observer
from softarm_core.arm_api import Arm
from softarm_core.config import ConfigError, load_arm_node_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group('cerebellar stage')
    g.add_argument('--variant', choices=(*VARIANT_NAMES, 'all'), default=None,
                   help='reading of eq. 8 (default: the config\'s); all = every variant')
    g.add_argument('--delta-hat', type=float, default=None,
                   help='eq. 12 threshold, fraction of the workspace (default: config)')
    g.add_argument('--max-iterations', type=int, default=None,
                   help='practice movements per target (default: config)')
    g.add_argument('--final-delta-hat', type=float, default=0.003,
                   help='continued practice to this threshold (0: skip that phase)')
    g.add_argument('--final-iterations', type=int, default=None,
                   help='practice movements per target in the continued phase '
                        '(default: --max-iterations)')
    kappa = g.add_mutually_exclusive_group()
    kappa.add_argument('--adaptive-kappa', action='store_true',
                       help='kappa scaled by the observed error (beyond the paper)')
    kappa.add_argument('--compare-kappa', action='store_true',
                       help='run fixed and adaptive kappa side by side')
    g.add_argument('--kappa', type=str, default=None,
                   help='kappa, one value or comma-separated per joint (default: config)')
    g.add_argument('--cerebellar-seed', type=int, default=0, help='phi_j and e draws')
    g.add_argument('--ablation', action='store_true',
                   help='also run each variant with one part taken out: phi_c fixed (no '
                        'gamma), kappa the other way (fixed <-> adaptive), no task memory')


@dataclass
class VariantRun:
    label: str
    variant: str
    adaptive_kappa: bool
    outcomes: list[PracticeOutcome]
    errors_pct: np.ndarray          # (n,) ground truth after the first phase
    initial_errors_pct: np.ndarray  # (n,) the map's movement alone
    final_outcomes: list[PracticeOutcome]
    final_errors_pct: np.ndarray    # (n,) after continued practice (NaN if skipped)
    replay_first_try: float         # fraction of stored tasks reached again on one movement
    clip_count: int
    delta_hat: float                # the first phase's threshold (fraction)


def ground_truth_success(errors_pct: np.ndarray, delta_hat: float) -> np.ndarray:
    """(n,) bool: true error (% of the workspace, NaN = not seen or not scored) within
    delta-hat (fraction); NaN counts as failed."""
    e = np.asarray(errors_pct, dtype=np.float64)
    return np.isfinite(e) & (np.nan_to_num(e, nan=np.inf) <= 100.0 * delta_hat)


def _summary(run: VariantRun, max_iterations: int, final_delta_hat: float) -> dict[str, Any]:
    ok = ground_truth_success(run.errors_pct, run.delta_hat)
    observed = np.array([o.reached for o in run.outcomes], dtype=bool)
    all_its = np.array([o.iterations for o in run.outcomes])
    its = all_its[ok]
    fin_ok = ground_truth_success(run.final_errors_pct, final_delta_hat) \
        if run.final_outcomes else None
    # continued practice skips unseen targets: its outcomes are those of the seen ones
    seen = np.isfinite(run.final_errors_pct)
    fin_its = np.array([o.iterations for o in run.final_outcomes])[fin_ok[seen]] \
        if fin_ok is not None else np.array([])

    def stat(fn, a):
        a = a[np.isfinite(a)] if a.dtype.kind == 'f' else a
        return float(fn(a)) if a.size else float('nan')

    out = {
        'variant': run.variant, 'adaptive_kappa': run.adaptive_kappa,
        'success_rate': float(ok.mean()),
        'observed_success_rate': float(observed.mean()),
        'success_at_0_iterations': float((ok & (all_its == 0)).mean()),
        'max_iterations': max_iterations,
        'median_iterations': stat(np.median, its),
        'p90_iterations': stat(lambda a: np.percentile(a, 90), its),
        'mean_final_error_pct': stat(np.mean, run.errors_pct),
        'median_final_error_pct': stat(np.median, run.errors_pct),
        'p95_final_error_pct': stat(lambda a: np.percentile(a, 95), run.errors_pct),
        'map_mean_error_pct': stat(np.mean, run.initial_errors_pct),
        'map_median_error_pct': stat(np.median, run.initial_errors_pct),
        'continued_delta_hat': final_delta_hat,
        'continued_success_rate': float(fin_ok.mean()) if fin_ok is not None else float('nan'),
        'continued_observed_success_rate': float(np.mean([o.reached for o in
                                                          run.final_outcomes]))
        if run.final_outcomes else float('nan'),
        'continued_median_iterations': stat(np.median, fin_its),
        'continued_mean_error_pct': stat(np.mean, run.final_errors_pct),
        'continued_median_error_pct': stat(np.median, run.final_errors_pct),
        'replay_first_try_rate': run.replay_first_try,
        'clipped_commands': run.clip_count,
    }
    # JSON has no NaN: an undefined figure (nothing reached, phase skipped) is null
    return {k: None if isinstance(v, float) and not np.isfinite(v) else v for k, v in out.items()}


class RecordingObserver:
    """An Observer that also keeps every hand observation (babbling's observed workspace)."""

    def __init__(self, inner: Observer) -> None:
        self.inner = inner
        self.hands: list[np.ndarray] = []

    def observe(self, arm: Arm, obj: str) -> np.ndarray | None:
        r = self.inner.observe(arm, obj)
        if obj == 'hand' and r is not None:
            self.hands.append(r)
        return r


def observed_extent(hands_r: np.ndarray, scale: np.ndarray | float) -> float:
    """The workspace extent in observation space: largest side of the box of the observed
    hands (n, d), after `scale` (pixels; 1 for triangulated points, m)."""
    px = np.asarray(hands_r, dtype=np.float64) * scale
    return float((px.max(axis=0) - px.min(axis=0)).max())


def pixel_scale(arm: Arm) -> np.ndarray:
    """(n_r,) pixels per normalized unit of r, camera order (u / W, v / H per camera)."""
    sizes = []
    for name in arm.camera_names:
        cam = arm.camera(name)
        sizes += [cam.width, cam.height]
    return np.array(sizes, dtype=np.float64)


def graph_rates(arm: str, ccfg: CerebellarCorrectorConfig,
                path: str | Path | None = None) -> GraphRates:
    """The rates the corrector node runs at with the simulator, from config/<arm>.yaml (or
    `path`): softarm_sim's joint_state_rate_hz and camera_rate_hz, the corrector's
    control_rate_hz and skip_settle_frames."""
    sim = load_arm_node_config(SimConfig, arm, SIM_NODE, path)
    return GraphRates(sim.joint_state_rate_hz, sim.camera_rate_hz, ccfg.control_rate_hz,
                      ccfg.skip_settle_frames)


def run_variant(arm: Arm, observer: Observer, smap: SensoryMotorMap, geometry: WristGeometry,
                targets: np.ndarray, extent_m: float, extent_px: float, scale: np.ndarray,
                cfg: CerebellumConfig, ccfg: CerebellarCorrectorConfig, max_iterations: int,
                final_delta_hat: float, final_iterations: int, label: str,
                progress: bool, hold=None, rates: GraphRates | None = None) -> VariantRun:
    """Practice every target through the node's `PracticeLoop`, run in-process by a
    `SimulatedGraph` at `rates` (default: the arm's config, `graph_rates`)."""
    cb = Cerebellum(cfg, arm.n_motors, extent_px, n_views=len(arm.camera_names), scale=scale,
                    metric=geometry.world_point if len(arm.camera_names) >= 2 else None)
    loop = PracticeLoop(cb, geometry, ccfg.movement, max_iterations, hold=hold)  # as the node
    graph = SimulatedGraph(arm, observer, smap.reach, rates or graph_rates(arm.name, ccfg))
    arm.reset()
    n = len(targets)
    outcomes: list[PracticeOutcome] = []
    errs, init_errs = np.full(n, np.nan), np.full(n, np.nan)
    visible: list[bool] = []
    bar = Progress(n, f'practice {label}', enabled=progress)
    for i, target in enumerate(targets):
        arm.place_target(target)
        r_t = observer.observe(arm, 'target')
        visible.append(r_t is not None)
        if r_t is None:
            outcomes.append(PracticeOutcome(False, max_iterations, False, np.inf))
            continue
        init_errs[i] = error_pct(_hand_after_map(arm, smap, r_t, ccfg), target, extent_m)
        outcomes.append(graph.practise(loop))
        errs[i] = error_pct(arm.marker_positions()['hand'], target, extent_m)
        done = sum(o.reached for o in outcomes)
        bar.update(i + 1, f'reached {done}/{i + 1}')
    bar.close()

    # replay: every stored task once, one movement, the same delta-hat
    stored = [i for i, o in enumerate(outcomes) if o.reached and visible[i]]
    replay_ok = 0
    loop.max_iterations = 1
    for i in stored:
        arm.place_target(targets[i])
        out = graph.practise(loop)
        replay_ok += int(out.reached and out.replayed)
    replay_rate = replay_ok / len(stored) if stored else float('nan')

    final_outcomes: list[PracticeOutcome] = []
    final_errs = np.full(n, np.nan)
    if final_delta_hat > 0:
        cb.cfg = dataclasses.replace(cb.cfg, delta_hat=final_delta_hat)
        loop.max_iterations = final_iterations
        bar = Progress(n, f'continued {label}', enabled=progress)
        for i, target in enumerate(targets):
            if not visible[i]:
                continue
            arm.place_target(target)
            final_outcomes.append(graph.practise(loop))
            final_errs[i] = error_pct(arm.marker_positions()['hand'], target, extent_m)
            bar.update(i + 1, f'reached {sum(o.reached for o in final_outcomes)}/{i + 1}')
        bar.close()
    return VariantRun(label, cfg.variant, cfg.adaptive_kappa, outcomes, errs, init_errs,
                      final_outcomes, final_errs, replay_rate, cb.clip_count, cfg.delta_hat)


def _hand_after_map(arm: Arm, smap: SensoryMotorMap, r_target: np.ndarray,
                    ccfg: CerebellarCorrectorConfig) -> np.ndarray:
    move_to(arm, smap.reach(r_target), ccfg.movement.settle_timeout_s)
    return arm.marker_positions()['hand']


def _parse_kappa(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(',')]
    except ValueError:
        raise ConfigError(f'--kappa: {text!r} is not a number or a comma-separated list') from None
    return values


def run_stage(args: argparse.Namespace, ctx) -> dict[str, Any]:
    """The stage function registered in experiment_cli.STAGES (ctx: experiment_cli.Context)."""
    from softarm_control.cli.experiment import train_map
    from softarm_sim.arms import model_path

    config_file = getattr(args, 'config', None)     # experiment_cli's --config
    ccfg = load_corrector_config(args.arm, config_file)
    rates = graph_rates(args.arm, ccfg, config_file)
    base = ccfg.cerebellum
    changes: dict[str, Any] = {'seed': args.cerebellar_seed}
    if args.delta_hat is not None:
        changes['delta_hat'] = args.delta_hat
    if args.kappa is not None:
        changes['kappa'] = _parse_kappa(args.kappa)
    base = dataclasses.replace(base, **changes)
    base.validate()
    max_it = args.max_iterations if args.max_iterations is not None else ccfg.max_iterations
    final_it = args.final_iterations if args.final_iterations is not None else max_it
    if max_it < 1 or final_it < 1:
        raise ConfigError('--max-iterations and --final-iterations must be >= 1')
    if not 0 <= args.final_delta_hat < 1:
        raise ConfigError('--final-delta-hat must be a fraction in [0, 1)')
    variants = list(VARIANT_NAMES) if args.variant == 'all' else [args.variant or base.variant]
    kappa_modes = [False, True] if args.compare_kappa else [args.adaptive_kappa]

    targets = make_test_targets(ctx.scratch_arm, args.targets, ctx.rngs['targets'])
    recorder = RecordingObserver(ctx.observer)
    babble_ctx = dataclasses.replace(ctx, observer=recorder)
    smap, babbled = train_map(args, babble_ctx)
    extent_m = workspace_extent(babbled.hand_positions)
    scale = pixel_scale(ctx.arm)
    geometry = WristGeometry.for_arm(ctx.arm, model_path(args.arm), ccfg.wrist_joint)
    metric = geometry.world_point if len(ctx.arm.camera_names) >= 2 else None
    if metric is None:
        extent_px = observed_extent(np.array(recorder.hands), scale)
    else:   # stereo: delta between triangulated points, extent of the triangulated hands
        points = [metric(r) for r in recorder.hands]
        extent_px = observed_extent(np.array([p for p in points if p is not None]), 1.0)
    hold = ServoPostureCommand.for_model(model_path(args.arm), ctx.arm.joint_names)

    results: dict[str, dict[str, Any]] = {}
    curves: dict[str, np.ndarray] = {}
    runs = [(f'{variant}{"+adaptive" if adaptive else ""}',
             dataclasses.replace(base, variant=variant, adaptive_kappa=adaptive))
            for variant in variants for adaptive in kappa_modes]
    if getattr(args, 'ablation', False):
        runs += ablations(runs)
    for label, cfg in runs:
        run = run_variant(ctx.arm, ctx.observer, smap, geometry, targets, extent_m,
                          extent_px, scale, cfg, ccfg, max_it, args.final_delta_hat,
                          final_it, label, ctx.progress, hold, rates)
        results[label] = _summary(run, max_it, args.final_delta_hat)
        curves[label] = learning_curve(run.outcomes, max_it)
    print(format_results(results, base.delta_hat))
    plot = getattr(args, 'plot', None)    # experiment_cli's --plot: the stage's PNG
    if plot is not None:
        plot_learning_curves(plot, curves, base.delta_hat, args.arm)
    best = max(results, key=lambda k: (results[k]['success_rate'],
                                       -_or(results[k]['median_iterations'], 1e9)))
    return {**results[best], 'best': best, 'delta_hat': base.delta_hat,
            'kappa': list(base.kappa), 'neurons': base.neurons,
            'workspace_extent_m': extent_m, 'workspace_extent_observed': extent_px,
            'delta_space': 'pixels' if metric is None else 'triangulated world',
            'steps': len(babbled.motors), 'map_neurons': smap.n_neurons,
            'results': results}


def ablations(runs: list[tuple[str, CerebellumConfig]]) -> list[tuple[str, CerebellumConfig]]:
    """Each (label, config) with one part of the rule taken out: phi_c fixed (eq. 5-7 off),
    kappa the other way (fixed <-> adaptive), no task memory (eq. 9 off)."""
    out = []
    for label, cfg in runs:
        other = 'fixed' if cfg.adaptive_kappa else 'adaptive'
        out += [(f'{label} phi fixed', dataclasses.replace(cfg, fixed_phi=True)),
                (f'{label} kappa {other}', dataclasses.replace(cfg, adaptive_kappa=not
                                                                 cfg.adaptive_kappa)),
                (f'{label} no memory', dataclasses.replace(cfg, memory=False))]
    return out


def learning_curve(outcomes: list[PracticeOutcome], max_iterations: int) -> np.ndarray:
    """(n_targets, max_iterations + 1) best observed delta (% of workspace) after k practice
    movements (column 0: the map alone); a finished practice keeps its last value."""
    rows = []
    for o in outcomes:
        d = np.array([o.initial_delta, *o.deltas], dtype=np.float64)
        d = np.minimum.accumulate(d)
        pad = np.full(max_iterations + 1 - min(d.size, max_iterations + 1), d[-1])
        rows.append(np.concatenate([d[:max_iterations + 1], pad]) * 100.0)
    return np.array(rows)


def plot_learning_curves(path: Path, curves: dict[str, np.ndarray], delta_hat: float,
                         arm: str) -> None:
    """Median and 90th percentile of the best error so far vs practice iteration."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, c in curves.items():
        c = np.where(np.isfinite(c), c, np.nan)
        k = np.arange(c.shape[1])
        line, = ax.plot(k[1:], np.nanmedian(c, axis=0)[1:], label=f'{label} (median)')
        ax.plot(k[1:], np.nanpercentile(c, 90, axis=0)[1:], ls=':', color=line.get_color())
    ax.axhline(100 * delta_hat, color='k', lw=0.8, ls='--', label='delta-hat')
    ax.set_yscale('log')
    ax.set_xlabel('practice iteration')
    ax.set_ylabel('best observed error, % of workspace (dotted: p90)')
    ax.set_title(f'cerebellar practice on {arm}')
    ax.legend(fontsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _or(value: float | None, default: float) -> float:
    return default if value is None else value


def format_results(results: dict[str, dict[str, Any]], delta_hat: float) -> str:
    cols = [('success_rate', 'success', '{:.0%}'),
            ('observed_success_rate', 'observed', '{:.0%}'),
            ('success_at_0_iterations', 'at 0 it', '{:.0%}'),
            ('median_iterations', 'med it', '{:.0f}'),
            ('p90_iterations', 'p90 it', '{:.0f}'), ('mean_final_error_pct', 'mean %', '{:.3f}'),
            ('median_final_error_pct', 'med %', '{:.3f}'),
            ('p95_final_error_pct', 'p95 %', '{:.3f}'),
            ('map_mean_error_pct', 'map mean %', '{:.3f}'),
            ('continued_success_rate', 'cont. success', '{:.0%}'),
            ('continued_mean_error_pct', 'cont. mean %', '{:.3f}'),
            ('continued_median_error_pct', 'cont. med %', '{:.3f}'),
            ('replay_first_try_rate', 'replay', '{:.0%}'),
            ('clipped_commands', 'clipped', '{}')]
    width = max(len(k) for k in results)
    head = f'{"variant":<{width}}  ' + '  '.join(f'{c[1]:>12}' for c in cols)
    lines = [f'cerebellar stage, delta-hat {delta_hat:.2%}; success = true error within '
             'delta-hat (ground truth), observed = psi = 1', head]
    for label, r in results.items():
        cells = []
        for key, _, fmt in cols:
            v = r[key]
            text = '-' if v is None else fmt.format(v)
            cells.append(f'{text:>12}')
        lines.append(f'{label:<{width}}  ' + '  '.join(cells))
    return '\n'.join(lines)
