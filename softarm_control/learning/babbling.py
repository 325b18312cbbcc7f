"""Motor babbling through the Arm API: the training loop of the map, the same for every arm.

One step: random motor command u (own seeded RNG) -> apply -> settle -> observe r (hand) and
Theta (encoders) -> `SensoryMotorMap.train_step(r, Theta, u)`. The ground-truth hand position
of every step is recorded as well: it defines the workspace extent the errors are scored in
(docs/design.md, "How results are measured"); the map never sees it.
"""

from __future__ import annotations

import dataclasses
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


RESUME_KIND = 'babble_session'


@dataclass
class BabbleCounts:
    steps: int = 0        # babbling movements completed (learned or skipped)
    updates: int = 0      # steps the map learned from
    unseen: int = 0       # steps whose hand was not seen by every camera: no update
    unsettled: int = 0    # steps whose settle timed out (still learned from)


class BabbleSession:
    """Babbling's own state, which a resumed session must continue: the command RNG and the
    counts. (The map's step count `t` drives the eps / sigma schedules and is saved with it.)

    `state()` is JSON-able and goes into the map file (`SensoryMotorMap.resume`); a session
    made `from_map` continues the random stream exactly, so N/2 steps + save + load + N/2
    steps give the same commands, and the same map, as N steps in one go. Commands may be
    drawn ahead of the steps that finish (babbling ahead: the next command goes out while
    the previous step is still being seen): `state()` is the stream from the first command
    drawn and not yet finished, so a resumed session draws that one again.
    """

    def __init__(self, seed: int) -> None:
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.counts = BabbleCounts()
        self._unfinished: list[dict] = []   # the stream's state before each unfinished draw

    def next_command(self, n_motors: int) -> np.ndarray:
        """(m,) the next babbling command, uniform in [0, 1]^m; unfinished until its
        `finish_step` (steps finish in the order their commands were drawn)."""
        self._unfinished.append(self.rng.bit_generator.state)
        return random_motor(self.rng, n_motors)

    def abandon(self) -> None:
        """The unfinished commands will not finish (babbling switched off): they stay drawn,
        and the stream goes on after them."""
        self._unfinished.clear()

    def finish_step(self, *, updated: bool, timed_out: bool) -> int:
        """Count a completed step (the oldest unfinished command's); returns the number of
        steps completed."""
        if self._unfinished:
            self._unfinished.pop(0)
        c = self.counts
        c.steps += 1
        c.updates += updated
        c.unseen += not updated
        c.unsettled += timed_out
        return c.steps

    def state(self) -> dict:
        rng = self._unfinished[0] if self._unfinished else self.rng.bit_generator.state
        return {'kind': RESUME_KIND, 'seed': self.seed, 'rng': rng,
                'counts': dataclasses.asdict(self.counts)}

    @classmethod
    def from_state(cls, state: dict) -> BabbleSession:
        """Inverse of `state()`; ValueError naming what is wrong."""
        try:
            if state.get('kind') != RESUME_KIND:
                raise ValueError(f'not a babbling session state (kind {state.get("kind")!r})')
            session = cls(int(state['seed']))
            session.rng.bit_generator.state = state['rng']
            session.counts = BabbleCounts(**{k: int(v) for k, v in state['counts'].items()})
        except (AttributeError, KeyError, TypeError, ValueError) as exc:
            raise ValueError(f'bad babbling resume state ({exc})') from None
        return session

    @classmethod
    def from_map(cls, smap: SensoryMotorMap, seed: int) -> BabbleSession:
        """The session saved with `smap`, or a fresh one (seed `seed`) if it has none."""
        return cls(seed) if smap.resume is None else cls.from_state(smap.resume)

    def attach(self, smap: SensoryMotorMap) -> SensoryMotorMap:
        """Put this session's state on `smap` (saved with it by `smap.save`)."""
        smap.resume = self.state()
        return smap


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
