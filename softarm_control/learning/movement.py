"""A movement of the arm: commands interpolated from a start to a goal, checked at every point q.

The cerebellar stage (paper eq. 11-12) needs movements that can be stopped on the way: at each
point q the hand is observed (through the same `Observer` the map was trained with) and a
check decides whether to stop there (psi = 1). Stopped "in place" means the command of that
point is held (the servos then bring the arm to rest at it).

`Interpolation` is the pure part the node uses with ROS time; `execute` runs a whole movement
in-process through the Arm API.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from softarm_control.vision.observation import Observer
from softarm_core.arm_api import Arm
from softarm_core.config import ConfigError


@dataclass
class MovementConfig:
    """Timing of a movement (simulated or node-clock seconds)."""

    duration_s: float = 0.5         # start -> goal
    check_interval_s: float = 0.01  # one point q every this much
    settle_timeout_s: float = 3.0   # after the goal (or the stop), wait for the arm to rest
    rest_frames: int = 3            # at rest, psi is checked on the mean of this many frames

    def validate(self) -> None:
        for key in ('duration_s', 'check_interval_s', 'settle_timeout_s'):
            if not getattr(self, key) > 0:
                raise ConfigError(f'movement.{key}: {getattr(self, key)} must be > 0')
        if self.rest_frames < 1:
            raise ConfigError(f'movement.rest_frames: {self.rest_frames} must be >= 1')
        if self.check_interval_s > self.duration_s:
            raise ConfigError(f'movement.check_interval_s: {self.check_interval_s} is longer '
                              f'than the movement ({self.duration_s} s)')


class Interpolation:
    """Linear interpolation of commands (m,) from `start` to `goal` over `duration_ns`,
    starting at time `t0_ns`."""

    def __init__(self, start: np.ndarray, goal: np.ndarray, t0_ns: int, duration_ns: int) -> None:
        self.start = np.asarray(start, dtype=np.float64)
        self.goal = np.asarray(goal, dtype=np.float64)
        if self.start.shape != self.goal.shape or self.start.ndim != 1:
            raise ValueError(f'start {self.start.shape} and goal {self.goal.shape} must be '
                             'equal (m,) shapes')
        if duration_ns <= 0:
            raise ValueError(f'duration must be positive, got {duration_ns} ns')
        self.t0_ns = int(t0_ns)
        self.duration_ns = int(duration_ns)

    def fraction(self, t_ns: int) -> float:
        """s in [0, 1]: how far along the path the command is at time t."""
        return float(np.clip((t_ns - self.t0_ns) / self.duration_ns, 0.0, 1.0))

    def at(self, t_ns: int) -> np.ndarray:
        """(m,) command at time t (the goal after the end)."""
        s = self.fraction(t_ns)
        return self.start + s * (self.goal - self.start)

    def done(self, t_ns: int) -> bool:
        return t_ns >= self.t0_ns + self.duration_ns


@dataclass
class MovementResult:
    reached: bool              # psi = 1 at some point q
    fraction: float            # path fraction of the held command (1.0 if not stopped)
    command: np.ndarray        # (m,) command held at the end
    points: int                # points q checked
    hand: np.ndarray | None    # last observation of the hand (None if it was out of view)


class ServoPostureCommand:
    """For position-servo arms: the command that holds the current posture, u = (theta - lo)
    / (hi - lo) per joint, from the actuators' control ranges in the arm's MJCF model (the
    linear motor -> joint map of `softarm_core.arm_api`). `for_model` gives None for an arm
    without position servos (the softarm: its hold is the last command)."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray) -> None:
        self.lo, self.hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)

    @classmethod
    def for_model(cls, model_file: str | Path,
                  joint_names: Sequence[str]) -> ServoPostureCommand | None:
        import mujoco
        model = mujoco.MjModel.from_xml_path(str(model_file))
        lo, hi = [], []
        for name in joint_names:
            jid = model.joint(name).id
            acts = [a for a in range(model.nu) if int(model.actuator_trnid[a, 0]) == jid
                    and model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE]
            if not acts:
                return None
            lo.append(model.actuator_ctrlrange[acts[0], 0])
            hi.append(model.actuator_ctrlrange[acts[0], 1])
        return cls(np.array(lo), np.array(hi))

    def __call__(self, joint_angles: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(joint_angles) - self.lo) / (self.hi - self.lo), 0.0, 1.0)


def observe_at_rest(arm: Arm, observer: Observer, frames: int) -> np.ndarray | None:
    """The hand's r averaged over `frames` observations of the resting arm (frame noise
    averages out; the arm does not move in between), None if any frame missed it."""
    seen = [observer.observe(arm, 'hand') for _ in range(frames)]
    if any(r is None for r in seen):
        return None
    return np.mean(seen, axis=0)


def move_to(arm: Arm, command: np.ndarray, timeout_s: float | None = None) -> None:
    """An unchecked movement: send `command` and let the arm settle there."""
    arm.apply_motor(command)
    arm.settle(timeout_s=timeout_s)


def execute(arm: Arm, observer: Observer, start: np.ndarray, goal: np.ndarray,
            check: Callable[[np.ndarray], bool], cfg: MovementConfig,
            hold: Callable[[np.ndarray], np.ndarray] | None = None) -> MovementResult:
    """Move from `start` to `goal` (commands (m,); the arm is assumed to rest at `start`),
    observing the hand at every point q; stop in place at the first q where `check(hand)`
    and the check still holds once the arm rests there (psi = 1 of eq. 12 at a point the arm
    stays at, so that storing that command reproduces the accurate reach).
    hold: encoder angles -> the command that keeps the arm where it is (position servos,
    `ServoPostureCommand`); None holds the command of the point q, which a lagging arm
    overshoots.

    After the interpolation the arm settles on the goal and is checked once more there.
    """
    step_ns = getattr(arm, 'timestep_ns', None) or 1_000_000
    n_per_point = max(1, int(round(cfg.check_interval_s * 1e9 / step_ns)))
    path = Interpolation(start, goal, 0, max(1, int(round(cfg.duration_s * 1e9))))
    t_ns = 0
    points = 0
    hand: np.ndarray | None = None
    while True:
        t_ns += n_per_point * step_ns
        command = path.at(t_ns)
        arm.apply_motor(command)
        arm.step(n_per_point)
        hand = observer.observe(arm, 'hand')
        points += 1
        if hand is not None and check(hand):
            # stop in place: hold the posture (or this command); psi is confirmed once the
            # arm rests there, else the movement goes on from here
            if hold is not None:
                command = hold(arm.joint_angles())
                arm.apply_motor(command)
            arm.settle(timeout_s=cfg.settle_timeout_s)
            hand = observe_at_rest(arm, observer, cfg.rest_frames)
            points += 1
            if hand is not None and check(hand):
                return MovementResult(True, path.fraction(t_ns), command, points, hand)
        if path.done(t_ns):
            break
    arm.settle(timeout_s=cfg.settle_timeout_s)
    hand = observe_at_rest(arm, observer, cfg.rest_frames)
    points += 1
    if hand is not None and check(hand):
        return MovementResult(True, 1.0, path.goal.copy(), points, hand)
    return MovementResult(False, 1.0, path.goal.copy(), points, hand)
