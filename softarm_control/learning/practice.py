"""Practice of one reaching task in-process: the map's movement, then the cerebellar stage.

The loop of the paper's improved algorithm (eq. 5-12) through the Arm API and an Observer:
the map's command V_s for the visual target, then up to `max_iterations` practice movements,
each one: bring the arm to the practice's start command, observe hand and wrist, gamma there
(`WristGeometry`), the next goal V_s + v_c (`Practice.next_goal`), the movement checked at
every point q (`movement.execute`), and storage on psi = 1 (`Practice.finish`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from softarm_control.learning.cerebellum import Cerebellum
from softarm_control.learning.movement import MovementConfig, execute, move_to, observe_at_rest
from softarm_control.learning.sofm import SensoryMotorMap
from softarm_control.learning.wrist_geometry import WristGeometry
from softarm_control.vision.observation import Observer
from softarm_core.arm_api import Arm


@dataclass
class PracticeOutcome:
    """One task's practice. `iterations` counts practice movements (0: V_s itself was
    accurate enough; a replayed stored task that succeeds takes 1)."""

    reached: bool
    iterations: int
    replayed: bool                 # the task was in memory: its stored correction was used
    final_delta: float             # observed |target - hand| / extent at the end (fraction)
    deltas: list[float] = field(default_factory=list)  # observed after each movement
    command: np.ndarray | None = None
    initial_delta: float = float('inf')   # observed with the map's command V_s alone


def practice_task(arm: Arm, observer: Observer, smap: SensoryMotorMap, cb: Cerebellum,
                  geometry: WristGeometry, r_target: np.ndarray, max_iterations: int,
                  movement: MovementConfig,
                  hold: Callable[[np.ndarray], np.ndarray] | None = None) -> PracticeOutcome:
    """Reach r_target (observation space) with the map, then practice until psi = 1 or
    `max_iterations` movements. Leaves the arm where the practice ended. hold: see
    `movement.execute` (stop in place at the posture)."""
    v_s = smap.reach(r_target)
    move_to(arm, v_s, movement.settle_timeout_s)
    session = cb.begin(r_target, v_s)
    replayed = session.stored is not None
    current = v_s
    hand = observe_at_rest(arm, observer, movement.rest_frames)
    delta = np.inf if hand is None else cb.delta(r_target, hand)
    initial = delta
    deltas: list[float] = []
    if hand is not None and delta <= cb.cfg.delta_hat and not replayed:
        # the map's own movement met delta-hat: nothing to correct (v_c = 0 stored)
        session.next_goal(0.0, delta)
        session.finish(True, 0.0, v_s, delta)
        return PracticeOutcome(True, 0, replayed, delta, deltas, v_s, delta)
    for _ in range(max_iterations):
        start = session.start_command()
        if not np.array_equal(start, current):
            move_to(arm, start, movement.settle_timeout_s)
            current = start
        hand = observe_at_rest(arm, observer, movement.rest_frames)
        wrist = observer.observe(arm, 'wrist')
        if hand is None or wrist is None:
            gamma, delta = 0.0, np.inf   # hand out of view: no angle, a blind try
        else:
            gamma = geometry.gamma(r_target, wrist, hand, arm.joint_angles())
            delta = cb.delta(r_target, hand)
        move = session.next_goal(gamma, delta)
        result = execute(arm, observer, move.start, move.goal, session.check, movement, hold)
        current = result.command
        end = np.inf if result.hand is None else cb.delta(r_target, result.hand)
        session.finish(result.reached, result.fraction, result.command, end)
        deltas.append(end)
        if result.reached:
            return PracticeOutcome(True, session.iterations, replayed, end, deltas, current,
                                   initial)
    final = deltas[-1] if deltas else delta
    if cb.variant.keeps_best and session.best_delta < final:
        # this reading keeps what worked: end on the best posture found
        move_to(arm, session.best_command, movement.settle_timeout_s)
        current = session.best_command
        hand = observe_at_rest(arm, observer, movement.rest_frames)
        final = np.inf if hand is None else cb.delta(r_target, hand)
    return PracticeOutcome(False, session.iterations, replayed, final, deltas, current,
                           initial)
