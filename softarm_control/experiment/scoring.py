"""Reach scoring as docs/design.md defines it (reusable by every stage and benchmark).

- Workspace extent: the largest side of the axis-aligned box of the hand positions reached
  during babbling, world coordinates, simulator ground truth.
- Test targets: hand positions of random motor commands drawn with their own seed (a stream
  disjoint from babbling's, see `seed_streams`), visible to every camera.
- Error of a reach: |hand - target| (ground truth, world) in % of the extent.

Usage by any controller:

    targets = make_test_targets(scratch_arm, n, seed)
    scores = score_reaches(arm, observer, targets, extent, lambda r: my_reach(arm, r))
    print(scores.summary.as_dict())
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from softarm_control.experiment.progress import Progress
from softarm_control.vision.observation import Observer
from softarm_core.arm_api import Arm
from softarm_sim.arms import reachable_targets

#: independent random streams of one experiment seed (np.random.SeedSequence spawn keys).
STREAMS = ('babble', 'targets', 'pixel_noise', 'map_init')


def seed_streams(seed: int) -> dict[str, np.random.Generator]:
    """One independent Generator per entry of STREAMS, all derived from `seed`."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {name: np.random.default_rng(child) for name, child in zip(STREAMS, children)}


def workspace_extent(hand_positions: np.ndarray) -> float:
    """hand_positions (n, 3) world, m -> the largest side of their bounding box, m."""
    p = np.asarray(hand_positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[0] < 2 or p.shape[1] != 3:
        raise ValueError(f'hand_positions: expected (n >= 2, 3), got {p.shape}')
    extent = float((p.max(axis=0) - p.min(axis=0)).max())
    if not extent > 0.0:
        raise ValueError('hand_positions: the hand never moved (zero workspace extent)')
    return extent


def error_pct(hands: np.ndarray, targets: np.ndarray, extent_m: float) -> np.ndarray:
    """(n,) or scalar: Euclidean distance of hands (.., 3) to targets (.., 3) in % of extent."""
    diff = np.asarray(hands, dtype=np.float64) - np.asarray(targets, dtype=np.float64)
    return 100.0 * np.linalg.norm(diff, axis=-1) / extent_m


@dataclass(frozen=True)
class ErrorSummary:
    mean_error_pct: float
    median_error_pct: float
    p95_error_pct: float
    max_error_pct: float
    n: int

    @staticmethod
    def of(errors_pct: np.ndarray) -> ErrorSummary:
        e = np.asarray(errors_pct, dtype=np.float64)
        e = e[np.isfinite(e)]
        if e.size == 0:
            nan = float('nan')
            return ErrorSummary(nan, nan, nan, nan, 0)
        return ErrorSummary(float(e.mean()), float(np.median(e)),
                            float(np.percentile(e, 95)), float(e.max()), int(e.size))

    def as_dict(self) -> dict[str, float | int]:
        return {'mean_error_pct': self.mean_error_pct, 'median_error_pct': self.median_error_pct,
                'p95_error_pct': self.p95_error_pct, 'max_error_pct': self.max_error_pct,
                'scored_targets': self.n}


@dataclass
class ReachScores:
    targets: np.ndarray       # (n, 3) world, m
    hands: np.ndarray         # (n, 3) hand after each reach (NaN if the target was unseen)
    errors_pct: np.ndarray    # (n,) NaN where the target was not visible to the observer
    unseen_targets: int

    @property
    def summary(self) -> ErrorSummary:
        return ErrorSummary.of(self.errors_pct)


def make_test_targets(scratch_arm: Arm, n: int, rng: np.random.Generator,
                      margin_px: float = 30.0) -> np.ndarray:
    """(n, 3) reachable, visible test targets. Resets and drives `scratch_arm`: pass an arm
    that is not being trained (or reset it afterwards)."""
    return reachable_targets(scratch_arm, n, rng, margin_px=margin_px)


def score_reaches(arm: Arm, observer: Observer, targets: np.ndarray, extent_m: float,
                  reach: Callable[[np.ndarray], object], *, progress: bool = True,
                  label: str = 'reaching') -> ReachScores:
    """For each target: place it, observe its r, call `reach(r_target)` (which moves `arm`),
    then score the ground-truth hand. Reaches start from wherever the previous one ended."""
    targets = np.asarray(targets, dtype=np.float64).reshape(-1, 3)
    hands = np.full_like(targets, np.nan)
    unseen = 0
    bar = Progress(len(targets), label, enabled=progress)
    for i, target in enumerate(targets):
        arm.place_target(target)
        r_target = observer.observe(arm, 'target')
        if r_target is None:
            unseen += 1
        else:
            reach(r_target)
            hands[i] = arm.marker_positions()['hand']
        bar.update(i + 1)
    bar.close()
    errors = error_pct(hands, targets, extent_m)
    return ReachScores(targets, hands, errors, unseen)


def prototype_consistency_px(arm: Arm, smap, observer: Observer,
                             sizes: list[tuple[int, int]]) -> np.ndarray:
    """(N,) for each neuron j: pixels between where V_j puts the hand and w_j^r.

    The redundancy diagnostic: a neuron whose V_j averages postures of different branches
    puts the hand away from the place it stands for. NaN where the hand is not visible.
    sizes: (width, height) per camera, in the order of r.
    """
    from softarm_control.vision.observation import denormalize_pixels
    out = np.full(smap.n_neurons, np.nan)
    nr = smap.dims.n_visual
    for j in range(smap.n_neurons):     # one arm movement per neuron: inherently serial
        arm.apply_motor(np.clip(smap.motors[j], 0.0, 1.0))
        arm.settle()
        r = observer.observe(arm, 'hand')
        if r is not None:
            diff = denormalize_pixels(r - smap.weights[j, :nr], sizes)
            out[j] = float(np.linalg.norm(diff, axis=1).mean())
    return out
