"""PNG plots of an experiment (matplotlib, Agg backend: no display needed).

- `plot_lattice`: the map's lattice (visual part of its weights, in one camera's pixels)
  over the hand positions seen while babbling and the test targets.
- `plot_errors`: reach error per target, untrained / basic / corrected / cerebellar side by side.
- `plot_learning_curve`: error against practice iteration, per target and the median.
- `write_plots`: all of them for one experiment.
Every file is written to a temp name and renamed, so a crash leaves no half-written PNG.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from softarm_control.experiment.procedure import STAGES, ExperimentResults  # noqa: E402
from softarm_core import atomic_write  # noqa: E402
from softarm_core.arm_api import CameraModel  # noqa: E402

_COLORS = {'untrained': '#bbbbbb', 'basic': '#1f77b4', 'corrected': '#2ca02c', 'cerebellar': '#d62728'}


def _save(fig: plt.Figure, path: Path) -> Path:
    try:
        with atomic_write.atomic_path(path, suffix='.png') as tmp:
            fig.savefig(tmp, dpi=110, bbox_inches='tight')
    finally:
        plt.close(fig)
    return Path(path)


def lattice_lines(points: np.ndarray, shape: Sequence[int]) -> list[np.ndarray]:
    """points (N, 2) of neurons in C order of lattice `shape` -> polylines (k, 2) joining
    lattice neighbours along every axis (a row per line)."""
    grid = np.asarray(points, dtype=np.float64).reshape(*shape, 2)
    lines = []
    for axis in range(len(shape)):
        moved = np.moveaxis(grid, axis, -2)          # (..., shape[axis], 2)
        lines.extend(moved.reshape(-1, shape[axis], 2))
    return lines


def plot_lattice(path: Path, neurons_px: np.ndarray, shape: Sequence[int],
                 hands_px: np.ndarray | None = None, targets_px: np.ndarray | None = None,
                 image_size: tuple[int, int] | None = None, title: str = '') -> Path:
    """neurons_px (N, 2), hands_px (n, 2), targets_px (k, 2): pixels (u, v) of one camera."""
    fig, ax = plt.subplots(figsize=(6.4, 5.4))
    if hands_px is not None and len(hands_px):
        h = np.asarray(hands_px)
        ax.scatter(h[:, 0], h[:, 1], s=3, c='#9ecae1', label=f'hand while babbling ({len(h)})',
                   zorder=1)
    for line in lattice_lines(neurons_px, shape):
        ax.plot(line[:, 0], line[:, 1], '-', color='#444444', lw=0.6, zorder=2)
    n = np.asarray(neurons_px)
    ax.scatter(n[:, 0], n[:, 1], s=6, c='k', label=f'neurons ({len(n)})', zorder=3)
    if targets_px is not None and len(targets_px):
        t = np.asarray(targets_px)
        ax.scatter(t[:, 0], t[:, 1], marker='x', s=40, c='#d62728', label='test targets',
                   zorder=4)
    if image_size is not None:
        ax.set_xlim(0, image_size[0])
        ax.set_ylim(image_size[1], 0)
    else:
        ax.invert_yaxis()               # image convention: v grows downwards
    ax.set_aspect('equal')
    ax.set_xlabel('u (px)')
    ax.set_ylabel('v (px)')
    ax.set_title(title or 'sensory map over the workspace')
    ax.legend(loc='upper right', fontsize=8)
    return _save(fig, path)


def plot_errors(path: Path, results: ExperimentResults) -> Path:
    """Grouped bars: error per target (% of workspace) of each stage that ran."""
    stages = [s for s in STAGES if any(v is not None for v in results.errors_pct(s))]
    n = len(results.targets)
    fig, ax = plt.subplots(figsize=(max(6.0, 0.35 * n + 2), 4.0))
    width = 0.8 / max(len(stages), 1)
    x = np.arange(n)
    for k, stage in enumerate(stages):
        vals = np.array([np.nan if v is None else v for v in results.errors_pct(stage)])
        mean = np.nanmean(vals) if np.isfinite(vals).any() else float('nan')
        ax.bar(x + (k - (len(stages) - 1) / 2) * width, vals, width, color=_COLORS[stage],
               label=f'{stage} (mean {mean:.2f}%)')
    ax.set_xticks(x, [str(t.index) for t in results.targets], fontsize=7)
    ax.set_xlabel('target')
    ax.set_ylabel('reach error (% of workspace)')
    ax.set_yscale('log')
    ax.set_title(f'{results.arm}: reach error per target')
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_learning_curve(path: Path, results: ExperimentResults) -> Path | None:
    """Error at the end of each practice iteration, per target (thin) and the median (bold);
    None if no target was practised."""
    curves = [np.array(results.curve_pct(t)) for t in results.targets if t.curve_m]
    if not curves:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    longest = max(int(c[:, 0].max()) for c in curves)
    grid = np.full((len(curves), longest + 1), np.nan)
    for row, c in zip(grid, curves):
        ax.plot(c[:, 0], c[:, 1], '-', color=_COLORS['cerebellar'], alpha=0.25, lw=0.8)
        its = c[:, 0].astype(int)
        row[its] = c[:, 1]
        # A target that stopped practising keeps its last error (it is done, not missing).
        last = its.max()
        row[last:] = c[-1, 1]
        for i in range(1, last + 1):   # fill iterations the corrector did not report
            if np.isnan(row[i]):
                row[i] = row[i - 1]
    first = min(int(c[:, 0].min()) for c in curves)
    ax.plot(np.arange(first, longest + 1), np.nanmedian(grid[:, first:], axis=0), '-',
            color='k', lw=2,
            label=f'median over {len(curves)} targets')
    basic = [v for v in results.errors_pct('basic') if v is not None]
    if basic:
        ax.axhline(float(np.mean(basic)), color=_COLORS['basic'], ls='--',
                   label=f'basic map, mean {np.mean(basic):.2f}%')
    ax.set_yscale('log')
    ax.set_xlabel('practice iteration')
    ax.set_ylabel('reach error (% of workspace)')
    ax.set_title(f'{results.arm}: cerebellar practice')
    ax.legend(fontsize=8)
    return _save(fig, path)


def write_plots(results: ExperimentResults, run_dir: Path, cameras: dict[str, CameraModel], *,
                map_file: str | Path | None = None, map_cameras: Sequence[str] | None = None,
                babble_hand_px: dict[str, np.ndarray] | None = None, lattice: bool = True,
                warn: Callable[[str], None] = print) -> list[Path]:
    """The experiment's PNGs in `run_dir`: lattice.png (if `lattice` and the map file
    exists), errors.png, learning_curve.png (if practice ran). cameras: the models of the
    cameras the map sees, in any order; map_cameras: their order in the map's r (default:
    sorted)."""
    run_dir = Path(run_dir)
    out = [plot_errors(run_dir / 'errors.png', results)]
    curve = plot_learning_curve(run_dir / 'learning_curve.png', results)
    if curve is None:
        warn('no learning curve: the cerebellar stage did not run')
    else:
        out.append(curve)
    if not lattice:
        return out
    if map_file is None or not Path(map_file).is_file():
        warn(f'no lattice plot: no map file {map_file}')
        return out
    from softarm_control.learning.sofm import MapFileError, SensoryMotorMap
    try:
        smap = SensoryMotorMap.load(map_file)
    except MapFileError as exc:
        warn(f'no lattice plot: {exc}')
        return out
    order = list(map_cameras) if map_cameras else sorted(cameras)
    cam = next((c for c in order if c in cameras), None)
    if cam is None or 2 * len(order) != smap.dims.n_visual:
        warn(f'no lattice plot: the map sees {smap.dims.n_visual // 2} camera(s), '
             f'cameras known here: {order}')
        return out
    k = order.index(cam)
    model = cameras[cam]
    size = np.array([model.width, model.height], dtype=np.float64)
    neurons_px = smap.weights[:, 2 * k:2 * k + 2] * size
    targets_px, _ = model.project(np.array([t.target for t in results.targets]))
    hands = (babble_hand_px or {}).get(cam)
    out.append(plot_lattice(run_dir / 'lattice.png', neurons_px, smap.shape, hands, targets_px,
                            (model.width, model.height),
                            f'{results.arm}: {smap.n_neurons}-neuron map, camera {cam}'))
    return out
