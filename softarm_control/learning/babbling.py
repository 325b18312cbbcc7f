"""Motor babbling through the Arm API: the training loop of the map, the same for every arm.

One step: random motor command u (own seeded RNG) -> apply -> settle -> observe r (hand) and
Theta (encoders) -> `SensoryMotorMap.train_step(r, Theta, u)`. The ground-truth hand position
of every step is recorded as well: it defines the workspace extent the errors are scored in
(DESIGN.md, "How results are measured"); the map never sees it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softarm_control.experiment.progress import Progress
from softarm_control.learning.sofm import SensoryMotorMap
from softarm_control.vision.observation import Observer
from softarm_core.arm_api import Arm


@dataclass
class BabbleResult:
    """What babbling did: commands (n, m), ground-truth hands (n, 3), counters."""

    motors: np.ndarray
    hand_positions: np.ndarray
    updates: int          # steps the map learned from (hand visible in every camera)
    invisible: int        # steps whose hand was not visible: no update
    unsettled: int        # steps whose settle timed out (still used: the arm is where it is)


def random_motor(rng: np.random.Generator, n_motors: int) -> np.ndarray:
    """A babbling command: uniform in [0, 1]^m."""
    return rng.uniform(0.0, 1.0, n_motors)


def babble(arm: Arm, smap: SensoryMotorMap, observer: Observer, steps: int,
           rng: np.random.Generator, *, progress: bool = True) -> BabbleResult:
    """Train `smap` for `steps` babbling movements of `arm`."""
    m = arm.n_motors
    motors = np.empty((steps, m))
    hands = np.empty((steps, 3))
    updates = invisible = unsettled = 0
    bar = Progress(steps, f'babbling {arm.name}', enabled=progress)
    for i in range(steps):
        u = random_motor(rng, m)
        arm.apply_motor(u)
        unsettled += not arm.settle()
        motors[i] = u
        hands[i] = arm.marker_positions()['hand']
        r = observer.observe(arm, 'hand')
        if r is None:
            invisible += 1
        else:
            smap.train_step(r, arm.joint_angles(), u)
            updates += 1
        bar.update(i + 1, f'updates {updates}')
    bar.close(f'updates {updates}, invisible {invisible}, unsettled {unsettled}')
    return BabbleResult(motors, hands, updates, invisible, unsettled)
