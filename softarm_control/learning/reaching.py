"""Reaching a visual target with a trained map: one coarse movement, then up to K visually
guided fine corrections (Ritter, Martinetz & Schulten: the observed hand error times the local
Jacobian), until the observed error is within a tolerance.

`CorrectedReach` is the procedure as a pure state machine (commands out, observations at rest
in), so the `sofm_controller` node and the in-process experiments run the same class:
`reach_with_map` drives it through the Arm API and an Observer; the node drives it with the
hand pixels of the arm at rest (its settle detection or the simulator's camera trigger).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from softarm_control.learning.sofm import SensoryMotorMap
from softarm_control.vision.observation import Observer
from softarm_core.arm_api import Arm


@dataclass
class ReachTrace:
    """The commands sent (k + 1, m) and the hand observations after each (None = unseen)."""

    motors: list[np.ndarray] = field(default_factory=list)
    observed: list[np.ndarray | None] = field(default_factory=list)


class CorrectedReach:
    """One reach: `command` is what to send; after the arm has come to rest there, `observe`
    takes the hand's r and says whether another (corrected) command follows. Once `done`,
    `command` is the reach's last command.

    corrections K = 0 is the map's answer alone (with the local linear term when the map has
    Jacobians). A correction is made while fewer than K were made, the hand is in view and
    the observed error |r_target - r_hand| (Euclidean, in r's normalized pixel units) is above
    `tolerance`. The K-th correction is sent without a view after it, unless `keep_best`:
    then it is viewed too, and when an earlier command was seen closer to the target (a
    correction that diverged, or a blind one), the reach ends by going back to the best one
    seen (one more movement, not viewed). The trace then holds that last command as well.

    `secant`: the corrections of one reach share one A, the first correction's A_c, refined
    after every viewed correction so that it maps the hand's observed displacement onto the
    command change that made it (Broyden's update of an inverse Jacobian,
    A += (du - A dr) dr^T / |dr|^2). A map's A_c averages the neighbourhood it was learned
    in; a reach whose corrections shrink the error by a fixed factor each (a step too short
    in a direction) gets the step that direction needs from its own movements.
    """

    def __init__(self, smap: SensoryMotorMap, r_target: np.ndarray, theta: np.ndarray | None,
                 corrections: int = 0, tolerance: float = 0.0, keep_best: bool = False,
                 secant: bool = False) -> None:
        if corrections < 0:
            raise ValueError(f'corrections: {corrections} must be >= 0')
        if tolerance < 0:
            raise ValueError(f'tolerance: {tolerance} must be >= 0')
        if corrections > 0 and smap.jacobians is None:
            raise ValueError('corrections need local linear maps (map.llm: true)')
        self.smap = smap
        self.r_target = np.asarray(r_target, dtype=np.float64)
        self.corrections = corrections
        self.tolerance = tolerance
        self.keep_best = keep_best
        self.secant = secant
        self._inverse: np.ndarray | None = None   # secant: this reach's A (m, n_r)
        posture = theta if smap.config.reach_posture_weight > 0 else None
        self.command = smap.reach(self.r_target, posture)
        self.trace = ReachTrace(motors=[self.command])
        self.returned_to: int | None = None   # keep_best: index of the command returned to
        self.done = corrections == 0

    @property
    def made(self) -> int:
        """Corrections sent so far (a keep_best return to an earlier command is none)."""
        return len(self.trace.motors) - 1 - (self.returned_to is not None)

    def observed_error(self) -> float:
        """|r_target - r_hand| of the view of the command in effect: the last view, or the
        best one's after a keep_best return (inf: none yet, or the hand was out of view)."""
        if not self.trace.observed:
            return float('inf')
        return self._error(self.trace.observed[-1 if self.returned_to is None
                                               else self.returned_to])

    def _error(self, seen: np.ndarray | None) -> float:
        """|r_target - r_hand| of one view (inf: the hand was out of view)."""
        return float('inf') if seen is None else float(np.linalg.norm(self.r_target - seen))

    def observe(self, r_hand: np.ndarray | None, theta: np.ndarray) -> bool:
        """The hand at rest after `command` (None: out of view). True: a corrected `command`
        is to be sent next (the reach is `done` when it is the last: no view after it);
        False: the reach is done (K made, within tolerance, or blind)."""
        if self.done:
            raise RuntimeError('the reach is done: nothing to observe for')
        self.trace.observed.append(None if r_hand is None else np.asarray(r_hand, np.float64))
        error = self.observed_error()
        if error <= self.tolerance:
            self.done = True          # close enough
            return False
        if r_hand is None or self.made >= self.corrections:   # blind, or the K-th viewed
            self.done = True
            return self._back_to_best(error)
        jacobian = self._secant_inverse(r_hand, theta) if self.secant else None
        self.command = self.smap.correct(self.command, self.r_target, r_hand, theta, jacobian)
        self.trace.motors.append(self.command)
        # the last correction needs no view, unless it is to be compared with the others
        self.done = not self.keep_best and self.made >= self.corrections
        return True

    def _secant_inverse(self, r_hand: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """This reach's A: the map's A_c at the first correction; then, after each viewed
        correction (the view before it seen too), Broyden's update with the commands sent
        (saturated, as the arm got them) and the hand's observed displacement."""
        if self._inverse is None:
            self._inverse = self.smap.correction_jacobian(r_hand, theta)
            return self._inverse
        before = self.trace.observed[-2]
        if before is not None:
            du = self.trace.motors[-1] - self.trace.motors[-2]
            dr = self.trace.observed[-1] - before
            moved = float(dr @ dr)
            if moved > 0.0:
                self._inverse += np.outer(du - self._inverse @ dr, dr) / moved
        return self._inverse

    def _back_to_best(self, error: float) -> bool:
        """keep_best: send the command seen closest to the target if it beats the last one."""
        if not self.keep_best:
            return False
        errors = [self._error(seen) for seen in self.trace.observed]
        best = int(np.argmin(errors))
        if not errors[best] < error:
            return False
        self.command, self.returned_to = self.trace.motors[best], best
        self.trace.motors.append(self.command)
        return True


def move(arm: Arm, u: np.ndarray) -> None:
    """Send u and wait for the arm to settle (a settle timeout still leaves it where it is)."""
    arm.apply_motor(u)
    arm.settle()


def reach_with_map(arm: Arm, smap: SensoryMotorMap, observer: Observer, r_target: np.ndarray,
                   corrections: int = 0, tolerance: float = 0.0, keep_best: bool = False,
                   at_rest: Callable[[], None] | None = None,
                   secant: bool = False) -> ReachTrace:
    """Move `arm` to the visual target r_target (n_r,) with `CorrectedReach`; returns what
    was commanded and seen. `at_rest` is called after every movement (the bench reads the
    ground truth there)."""
    reach = CorrectedReach(smap, r_target, arm.joint_angles(), corrections, tolerance,
                           keep_best, secant)
    while True:
        move(arm, reach.command)
        if at_rest is not None:
            at_rest()
        if reach.done or not reach.observe(observer.observe(arm, 'hand'), arm.joint_angles()):
            return reach.trace
