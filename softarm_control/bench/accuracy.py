"""Reach accuracy for the benchmark report: basic map, local linear maps, cerebellar variants.

Everything here calls the experiment's own pieces (`experiment_cli.make_context`,
`babbling.babble`, `evaluation.score_reaches`, `reaching.reach_with_map`,
`cerebellar_experiment.run_variant`); this module only arranges them so that one babbling
run per arm and vision mode serves every row and every point of the learning curve:

- `record_babbling` runs `babble` once for the largest step count with a `SampleRecorder` in
  place of the map: the (r, Theta, u) samples the map would have learned from, in order.
- `train_on_prefix(recording, n)` replays the first n samples into a fresh map: the same
  map `softarm experiment --steps n` trains (same seeds, same schedule length n), since the
  babbling commands and observations of the first n steps do not depend on the run's length.
- The map is trained with local Jacobians; the basic map's rows use a view of it without
  them (`basic_view`): learning A_j does not change w_j or V_j (sofm.train_step), so it is
  the basic map of the same run.

Errors come from the simulator's ground truth (docs/design.md, "How results are measured");
success of every row is ground-truth error <= delta-hat (the cerebellar threshold; a
cerebellar row within its iteration budget, a target not seen or not scored failed); a
cerebellar row also gives the stage's own psi = 1 as `observed_success_rate`.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from softarm_control.cli import experiment as experiment_cli
from softarm_control.cli.experiment import Context
from softarm_control.experiment import cerebellar as cerebellar_experiment
from softarm_control.experiment.scoring import (
    ErrorSummary,
    error_pct,
    score_reaches,
    workspace_extent,
)
from softarm_control.learning.babbling import babble
from softarm_control.learning.reaching import reach_with_map
from softarm_control.learning.sofm import MapDims, SensoryMotorMap
from softarm_control.params.cerebellar_corrector import load_corrector_config
from softarm_control.vision.observation import visual_dims


@dataclass
class SampleRecorder:
    """Stands in for the map during `babble`: keeps every training sample, in order."""

    r: list[np.ndarray] = field(default_factory=list)
    theta: list[np.ndarray] = field(default_factory=list)
    u: list[np.ndarray] = field(default_factory=list)
    step: list[int] = field(default_factory=list)   # babbling step index of each sample

    def train_step(self, r: np.ndarray, theta: np.ndarray, u: np.ndarray) -> int:
        self.r.append(np.array(r, dtype=np.float64))
        self.theta.append(np.array(theta, dtype=np.float64))
        self.u.append(np.array(u, dtype=np.float64))
        self.step.append(len(self.step))   # the update count; record_babbling maps it to steps
        return -1


@dataclass
class Recording:
    """One babbling run: samples (visible steps only) and every step's ground-truth hand."""

    arm: str
    samples: SampleRecorder
    hands: np.ndarray          # (steps, 3) world, m
    steps: int


def experiment_args(arm: str, vision: str, seed: int, steps: int, targets: int,
                    extra: list[str] | None = None) -> argparse.Namespace:
    """The `softarm experiment --stage cerebellar` arguments for these settings (defaults
    from the experiment's own parsers, so the benchmark runs what the CLI runs)."""
    parser = argparse.ArgumentParser()
    experiment_cli.add_arguments(parser)     # registers the cerebellar stage's options too
    return parser.parse_args(['--arm', arm, '--vision', vision, '--seed', str(seed),
                              '--steps', str(steps), '--targets', str(targets), '--quiet',
                              '--map', 'llm', *(extra or [])])


def record_babbling(ctx: Context, steps: int, progress: bool) -> Recording:
    """`steps` babbling movements of ctx.arm, recorded (the map itself is not trained)."""
    recorder = SampleRecorder()
    ctx.arm.reset()
    result = babble(ctx.arm, recorder, ctx.observer, steps, ctx.rngs['babble'],
                    progress=progress)
    # babble trains only on steps whose hand was visible: find each sample's step by its
    # command (the samples are those steps' commands, in order)
    j = 0
    for i, u in enumerate(recorder.u):
        while not np.array_equal(result.motors[j], u):
            j += 1
        recorder.step[i] = j
        j += 1
    return Recording(ctx.arm.name, recorder, result.hand_positions, steps)


def train_on_prefix(ctx: Context, rec: Recording, steps: int) -> tuple[SensoryMotorMap, float, float]:
    """(map with Jacobians, extent_m, extent_px) after the first `steps` babbling steps."""
    arm = ctx.arm
    cfg = dataclasses.replace(ctx.config.map, steps=steps, llm=True)
    dims = MapDims(arm.name, visual_dims(arm), len(arm.joint_names), arm.n_motors)
    smap = SensoryMotorMap(cfg, dims)
    s = rec.samples
    n = int(np.searchsorted(np.asarray(s.step), steps))
    for i in range(n):
        smap.train_step(s.r[i], s.theta[i], s.u[i])
    extent_m = workspace_extent(rec.hands[:steps])
    scale = cerebellar_experiment.pixel_scale(arm)
    extent_px = cerebellar_experiment.observed_extent(np.array(s.r[:n]), scale) if n else 0.0
    return smap, extent_m, extent_px


def observed_hands(rec: Recording, steps: int) -> np.ndarray:
    """(n, n_r) hand observations of the first `steps` babbling steps."""
    n = int(np.searchsorted(np.asarray(rec.samples.step), steps))
    return np.array(rec.samples.r[:n])


def basic_view(smap: SensoryMotorMap) -> SensoryMotorMap:
    """The same map without its local Jacobians (shares the arrays; reach gives V_s)."""
    view = copy.copy(smap)
    view.jacobians = None
    return view


def error_row(errors_pct: np.ndarray, extent_m: float, delta_hat: float) -> dict[str, Any]:
    """Mean / median / p95 error in % and mm, and the share of targets within delta-hat."""
    e = np.asarray(errors_pct, dtype=np.float64)
    s = ErrorSummary.of(e)
    mm = 10.0 * extent_m          # % of extent -> mm
    finite = e[np.isfinite(e)]
    return {'mean_pct': s.mean_error_pct, 'median_pct': s.median_error_pct,
            'p95_pct': s.p95_error_pct, 'mean_mm': s.mean_error_pct * mm,
            'median_mm': s.median_error_pct * mm, 'p95_mm': s.p95_error_pct * mm,
            'within_delta_hat': float((finite <= 100.0 * delta_hat).mean()) if finite.size
            else float('nan'), 'scored': s.n}


def score_map(ctx: Context, smap: SensoryMotorMap, targets: np.ndarray, extent_m: float,
              corrections: int, label: str, progress: bool) -> np.ndarray:
    """(n,) ground-truth errors in % of the workspace for reaches with `smap`."""
    ctx.arm.reset()
    scores = score_reaches(ctx.arm, ctx.observer, targets, extent_m,
                           experiment_cli.configured_reach(ctx, smap, corrections),
                           progress=progress, label=label)
    return scores.errors_pct


def correction_curve(ctx: Context, smap: SensoryMotorMap, targets: np.ndarray, extent_m: float,
                     k_max: int, progress: bool) -> dict[str, Any]:
    """Ground-truth error after K = 0 .. k_max visually guided corrections, per K.

    One reach with K = k_max, tolerance 0 and no keep_best (with the config's secant) per
    target: its first K + 1 commands are those a reach with K corrections sends (the chain
    does not depend on K), so the truth after each movement is the error for that K (up to
    the pixel noise of the views and where the previous reach left the arm). A reach that
    ends early (hand out of view) keeps its last position for the larger K, as the reach
    with that K would.
    """
    ctx.arm.reset()
    hands: list[list[np.ndarray]] = []

    def reach(r: np.ndarray) -> None:
        seen: list[np.ndarray] = []
        reach_with_map(ctx.arm, smap, ctx.observer, r, k_max,
                       at_rest=lambda: seen.append(ctx.arm.marker_positions()['hand']),
                       secant=ctx.config.correction_secant)
        hands.append(seen + [seen[-1]] * (k_max + 1 - len(seen)))

    scores = score_reaches(ctx.arm, ctx.observer, targets, extent_m, reach, progress=progress,
                           label=f'{ctx.arm.name} K = 0..{k_max}')
    per_k = np.full((len(targets), k_max + 1), np.nan)   # unseen targets stay NaN
    seen_targets = np.isfinite(scores.hands[:, 0])
    if hands:
        per_k[seen_targets] = error_pct(np.asarray(hands),
                                        scores.targets[seen_targets][:, None, :], extent_m)
    rows = [ErrorSummary.of(per_k[:, k]) for k in range(k_max + 1)]
    return {'k': list(range(k_max + 1)), 'mean_pct': [r.mean_error_pct for r in rows],
            'median_pct': [r.median_error_pct for r in rows],
            'p95_pct': [r.p95_error_pct for r in rows], 'targets': len(targets)}


@dataclass
class CerebellarSizes:
    variants: list[str]
    targets: int
    max_iterations: int
    final_delta_hat: float          # continued practice (0 = skip)
    final_iterations: int


def cerebellar_rows(ctx: Context, smap: SensoryMotorMap, targets: np.ndarray, extent_m: float,
                    hands_r: np.ndarray, sizes: CerebellarSizes, seed: int,
                    progress: bool) -> dict[str, dict[str, Any]]:
    """One row per variant: `cerebellar_experiment.run_variant` on the basic map, set up as
    `cerebellar_experiment.run_stage` sets it up (the node's practice loop at the graph's
    rates from the arm's config: points q at the camera rate). hands_r (n, n_r): the hand observations of
    the babbling the map learned from (delta-hat's reference extent)."""
    from softarm_control.learning.movement import ServoPostureCommand
    from softarm_control.learning.wrist_geometry import WristGeometry
    from softarm_sim.arms import model_path
    arm = ctx.arm
    ccfg = load_corrector_config(arm.name)
    base = dataclasses.replace(ccfg.cerebellum, seed=seed)
    geometry = WristGeometry.for_arm(arm, model_path(arm.name), ccfg.wrist_joint)
    scale = cerebellar_experiment.pixel_scale(arm)
    metric = geometry.world_point if len(arm.camera_names) >= 2 else None
    if metric is None:
        extent_obs = cerebellar_experiment.observed_extent(hands_r, scale)
    else:   # stereo: delta between triangulated points (as run_stage does)
        points = [p for p in (metric(r) for r in hands_r) if p is not None]
        extent_obs = cerebellar_experiment.observed_extent(np.array(points), 1.0)
    hold = ServoPostureCommand.for_model(model_path(arm.name), arm.joint_names)
    view = basic_view(smap)
    rows: dict[str, dict[str, Any]] = {}
    for variant in sizes.variants:
        cfg = dataclasses.replace(base, variant=variant)
        run = cerebellar_experiment.run_variant(
            arm, ctx.observer, view, geometry, targets[:sizes.targets], extent_m, extent_obs,
            scale, cfg, ccfg, sizes.max_iterations, sizes.final_delta_hat,
            sizes.final_iterations, f'{arm.name} {variant}', progress, hold)
        summary = cerebellar_experiment._summary(run, sizes.max_iterations, sizes.final_delta_hat)
        row = error_row(run.errors_pct, extent_m, cfg.delta_hat)
        row.update(success_rate=summary['success_rate'],
                   observed_success_rate=summary['observed_success_rate'],
                   success_at_0_iterations=summary['success_at_0_iterations'],
                   median_iterations=summary['median_iterations'],
                   p90_iterations=summary['p90_iterations'],
                   max_iterations=sizes.max_iterations, delta_hat=cfg.delta_hat,
                   map_mean_pct=summary['map_mean_error_pct'],
                   replay_first_try_rate=summary['replay_first_try_rate'])
        if sizes.final_delta_hat > 0:
            fin = error_row(run.final_errors_pct, extent_m, sizes.final_delta_hat)
            row.update(continued_delta_hat=sizes.final_delta_hat,
                       continued_success_rate=summary['continued_success_rate'],
                       continued_observed_success_rate=summary[
                           'continued_observed_success_rate'],
                       continued_median_iterations=summary['continued_median_iterations'],
                       continued_mean_pct=fin['mean_pct'], continued_median_pct=fin['median_pct'],
                       continued_mean_mm=fin['mean_mm'])
        rows[variant] = row
    return rows
