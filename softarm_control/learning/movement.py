"""A movement of the arm: commands interpolated from a start to a goal, checked at every point q.

The cerebellar stage (paper eq. 11-12) needs movements that can be stopped on the way: at each
point q (each hand frame while the movement runs) `softarm_control.learning.practice.
PracticeLoop` checks psi; stopped "in place" means the posture the encoders read is held
(`ServoPostureCommand`), or the command of that point on an arm without position servos.

`Interpolation` is the path on the loop's clock; `move_to` an unchecked movement in-process
(scoring, tests).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from softarm_core.arm_api import Arm
from softarm_core.config import ConfigError, require_positive


@dataclass
class MovementConfig:
    """Timing of a movement (simulated or node-clock seconds)."""

    duration_s: float = 0.5         # start -> goal
    settle_timeout_s: float = 3.0   # after the goal (or the stop), wait for the arm to rest
    rest_frames: int = 3            # at rest, psi is checked on the mean of this many frames
    confirm_looks: int = 1          # psi = 1 at rest counts when this many looks in a row,
    #                                 each on rest_frames fresh frames, say so (2: a second
    #                                 look, free of the first one's lucky noise)

    def validate(self) -> None:
        require_positive(self, ('duration_s', 'settle_timeout_s'), 'movement.')
        if self.rest_frames < 1:
            raise ConfigError(f'movement.rest_frames: {self.rest_frames} must be >= 1')
        if self.confirm_looks < 1:
            raise ConfigError(f'movement.confirm_looks: {self.confirm_looks} must be >= 1')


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


def move_to(arm: Arm, command: np.ndarray, timeout_s: float | None = None) -> None:
    """An unchecked movement: send `command` and let the arm settle there."""
    arm.apply_motor(command)
    arm.settle(timeout_s=timeout_s)
