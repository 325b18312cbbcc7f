"""Reaching a visual target with a trained map: one coarse movement, then K visually guided
fine corrections (Ritter, Martinetz & Schulten: the observed hand error times the local
Jacobian). Pure: talks to the arm through the Arm API and to the camera through an Observer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from softarm_control.learning.sofm import SensoryMotorMap
from softarm_control.vision.observation import Observer
from softarm_core.arm_api import Arm


@dataclass
class ReachTrace:
    """The commands sent (K + 1, m) and the hand observations after each (None = unseen)."""

    motors: list[np.ndarray] = field(default_factory=list)
    observed: list[np.ndarray | None] = field(default_factory=list)


def move(arm: Arm, u: np.ndarray) -> None:
    """Send u and wait for the arm to settle (a settle timeout still leaves it where it is)."""
    arm.apply_motor(u)
    arm.settle()


def reach_with_map(arm: Arm, smap: SensoryMotorMap, observer: Observer, r_target: np.ndarray,
                   corrections: int = 0) -> ReachTrace:
    """Move `arm` to the visual target r_target (n_r,); returns what was commanded."""
    if corrections > 0 and smap.jacobians is None:
        raise ValueError('corrections need local linear maps (map.llm: true)')
    trace = ReachTrace()
    theta = arm.joint_angles() if smap.config.reach_posture_weight > 0 else None
    u = smap.reach(r_target, theta)
    for k in range(corrections + 1):
        if k > 0:
            r_hand = trace.observed[-1]
            if r_hand is None:      # hand out of view: no visual feedback to correct with
                break
            u = smap.correct(u, r_target, r_hand, arm.joint_angles())
        move(arm, u)
        trace.motors.append(u)
        trace.observed.append(observer.observe(arm, 'hand') if k < corrections else None)
    return trace
