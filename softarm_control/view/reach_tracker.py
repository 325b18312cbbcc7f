"""The reach error per target as a run goes, from target and hand positions (pure numpy).

A new target begins when the target point moves by more than `new_target_m`; the error a
target is left with is the hand-target distance just before the next one was placed (as the
experiment scores it: where the arm ended up). Ground truth in simulation (sim/target,
sim/hand), triangulated points (visual/*) on the real arm.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ReachState:
    target_index: int                 # targets seen so far - 1
    error_m: float                    # |hand - target| now
    final_errors_m: list[float] = field(default_factory=list)   # per earlier target
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    hand: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def as_json(self) -> dict:
        return {'target_index': self.target_index, 'error_mm': 1e3 * self.error_m,
                'final_errors_mm': [1e3 * e for e in self.final_errors_m],
                'target': [float(v) for v in self.target], 'hand': [float(v) for v in self.hand]}


class ReachTracker:
    def __init__(self, new_target_m: float = 1e-3) -> None:
        self.new_target_m = new_target_m
        self._target: np.ndarray | None = None
        self._index = -1
        self._error = float('nan')
        self._finals: list[float] = []

    def update(self, target: np.ndarray, hand: np.ndarray) -> ReachState:
        """Target and hand (3,) m at one instant -> the state after it. ValueError (and no
        change) for points whose distance is not a finite number (finite coordinates near
        1e308 overflow it)."""
        target = np.asarray(target, dtype=np.float64)
        hand = np.asarray(hand, dtype=np.float64)
        with np.errstate(over='ignore', invalid='ignore'):
            error = float(np.linalg.norm(hand - target))
            moved = None if self._target is None else float(np.linalg.norm(target - self._target))
        if not np.isfinite(error) or (moved is not None and not np.isfinite(moved)):
            raise ValueError(f'hand {hand} and target {target}: their distance (or the '
                             f'target\'s from the last) overflows')
        if moved is None or moved > self.new_target_m:
            if self._target is not None:
                self._finals.append(self._error)
            self._target = target.copy()
            self._index += 1
        self._error = error
        return ReachState(self._index, self._error, list(self._finals), target, hand)
