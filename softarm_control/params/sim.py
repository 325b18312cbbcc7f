"""The `softarm_sim` section of config/<arm>.yaml: the simulator node's parameters.

    softarm_sim:
      ros__parameters:
        speed_factor: 1.0
        camera_rate_hz: 10.0
        model: {seed: 0, camera_width: 640, ...}    # softarm_sim.arms.ArmConfig
"""

from __future__ import annotations

from dataclasses import dataclass, field

from softarm_core.config import ConfigError, check_arm, require_positive
from softarm_sim.arms import NODE_NAME as NODE_NAME  # the section ArmConfig is read from
from softarm_sim.arms import ArmConfig


@dataclass
class SimConfig:
    """Parameters of the `softarm_sim` node (YAML section `softarm_sim`)."""

    arm: str = 'planar'                  # shared key of every node (`/**`)
    speed_factor: float = 1.0            # simulated / wall time; 0 = as fast as possible
    joint_state_rate_hz: float = 250.0   # joint_states (and sim/*, clock) per simulated s,
                                         # and at most per wall s
    camera_rate_hz: float = 10.0         # frames per simulated s, every camera
    publish_cameras: bool = True
    diagnostics_period_s: float = 1.0    # wall s
    target_seed: int = 1                 # stream of sim/random_target
    warn_throttle_s: float = 2.0         # at most one warning per kind of bad input per this
    model: ArmConfig = field(default_factory=ArmConfig)

    def validate(self) -> None:
        check_arm(self.arm)
        if self.speed_factor < 0:
            raise ConfigError(f'speed_factor: {self.speed_factor} must be >= 0 '
                              '(0 = as fast as possible)')
        require_positive(self, ('joint_state_rate_hz', 'camera_rate_hz', 'diagnostics_period_s'))
