"""Babbling samples (u, r, Theta) from a recorded stream of messages: the pairing rule.

A babbling bag holds `motor_command` (the random command u), `joint_states` (Theta, with
velocities) and `camera/<cam>/hand_px` per camera (the hand's pixels), interleaved in time.
The rule that turns them into the samples the map learns from, per command k with window
W_k = (t_k, t_{k+1}) (bag times; the last window runs to the end of the bag):

1. Theta = the positions of the LAST joint_states in W_k: where the arm came to rest before
   the next command (the controller sends the next one only after settling or a timeout).
   No joint_states in W_k: the step is skipped (`no_joint_states`).
2. The step is settled if that last message has every |velocity| < `settle_velocity`.
   Settle onset = the first joint_states of W_k from which on every one is settled.
3. r = per camera, the LAST hand_px in W_k at or after the settle onset (a pixel of the
   resting posture), normalized by the camera's image size (`observation.normalize_pixels`).
   A camera without one: the hand was not visible, the step is skipped (`invisible`), as
   online babbling skips it.
4. An unsettled step (timeout): `unsettled='use'` learns from it anyway, with the last
   pixels of W_k (online babbling does the same: the arm is where it is); 'skip' drops it.

Messages before the first command are ignored. Pure: events in, samples out.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from softarm_control.learning.sofm import SensoryMotorMap
from softarm_control.vision.observation import normalize_pixels


@dataclass(frozen=True)
class MotorEvent:
    t_ns: int
    u: np.ndarray         # (m,)


@dataclass(frozen=True)
class JointEvent:
    t_ns: int
    position: np.ndarray  # (J,) rad
    velocity: np.ndarray  # (J,) rad/s


@dataclass(frozen=True)
class PixelEvent:
    t_ns: int
    camera: str
    uv: np.ndarray        # (2,) px


Event = MotorEvent | JointEvent | PixelEvent


@dataclass(frozen=True)
class PairingRule:
    settle_velocity: float = 0.02                # rad/s
    unsettled: Literal['use', 'skip'] = 'use'

    def validate(self) -> None:
        if not self.settle_velocity > 0:
            raise ValueError(f'settle velocity {self.settle_velocity} rad/s must be > 0')
        if self.unsettled not in ('use', 'skip'):
            raise ValueError(f'unsettled: {self.unsettled!r} is not one of use, skip')


@dataclass(frozen=True)
class Sample:
    u: np.ndarray       # (m,)
    r: np.ndarray       # (2 * n_cameras,) normalized
    theta: np.ndarray   # (J,)
    t_ns: int           # time of the command
    settled: bool


@dataclass
class PairingReport:
    commands: int = 0
    samples: int = 0
    invisible: int = 0
    no_joint_states: int = 0
    unsettled: int = 0          # unsettled steps (used or skipped, per the rule)
    skipped_unsettled: int = 0
    notes: list[str] = field(default_factory=list)

    def summary(self) -> str:
        return (f'{self.commands} commands -> {self.samples} samples (invisible '
                f'{self.invisible}, no joint_states {self.no_joint_states}, unsettled '
                f'{self.unsettled}, of which skipped {self.skipped_unsettled})')


def pair_samples(events: Iterable[Event], cameras: Sequence[str],
                 sizes: Sequence[tuple[int, int]],
                 rule: PairingRule = PairingRule()) -> tuple[list[Sample], PairingReport]:
    """Samples of the babbling in `events` (in bag order), per the module's rule.

    cameras: the order of r; sizes: (width, height) of each camera's images.
    """
    rule.validate()
    report = PairingReport()
    samples: list[Sample] = []
    command: MotorEvent | None = None
    window: list[Event] = []
    for ev in events:
        if isinstance(ev, MotorEvent):
            if command is not None:
                _close(command, window, cameras, sizes, rule, samples, report)
            command, window = ev, []
        elif command is not None:
            window.append(ev)
    if command is not None:
        _close(command, window, cameras, sizes, rule, samples, report)
    return samples, report


def _close(command: MotorEvent, window: list[Event], cameras: Sequence[str],
           sizes: Sequence[tuple[int, int]], rule: PairingRule, samples: list[Sample],
           report: PairingReport) -> None:
    report.commands += 1
    joints = [e for e in window if isinstance(e, JointEvent)]
    if not joints:
        report.no_joint_states += 1
        return
    slow = [bool(np.all(np.abs(j.velocity) < rule.settle_velocity)) for j in joints]
    settled = slow[-1]
    if settled:
        first = len(slow) - 1
        while first > 0 and slow[first - 1]:
            first -= 1
        onset = joints[first].t_ns
    else:
        report.unsettled += 1
        if rule.unsettled == 'skip':
            report.skipped_unsettled += 1
            return
        onset = command.t_ns
    last_px: dict[str, np.ndarray] = {}
    for e in window:
        if isinstance(e, PixelEvent) and e.t_ns >= onset and e.camera in cameras:
            last_px[e.camera] = e.uv
    if any(c not in last_px for c in cameras):
        report.invisible += 1
        return
    r = normalize_pixels(np.array([last_px[c] for c in cameras]), sizes)
    samples.append(Sample(command.u, r, joints[-1].position, command.t_ns, settled))
    report.samples += 1


#: How many stamps `remember` keeps by default (babbling ahead needs the last two captures').
REMEMBERED = 32


def remember(by_stamp: dict, stamp_ns: int, value: object, keep: int = REMEMBERED) -> None:
    """by_stamp[stamp_ns] = value, keeping the `keep` newest stamps (insertion order): what
    a node observed by stamp, so that a step finished later pairs with its own view."""
    by_stamp[stamp_ns] = value
    while len(by_stamp) > keep:
        del by_stamp[next(iter(by_stamp))]


def remember_view(by_stamp: dict, stamp_ns: int, cam: str, view: object,
                  keep: int = REMEMBERED) -> None:
    """by_stamp[stamp_ns][cam] = view, as `remember` keeps stamps: every camera's view of
    one stamp, gathered as each camera's message comes."""
    remember(by_stamp, stamp_ns, {**by_stamp.get(stamp_ns, {}), cam: view}, keep)


def train_on_samples(smap: SensoryMotorMap, samples: Iterable[Sample]) -> int:
    """Feed the samples, in order, to the map's babbling update. Returns how many."""
    n = 0
    for s in samples:
        smap.train_step(s.r, s.theta, s.u)
        n += 1
    return n
