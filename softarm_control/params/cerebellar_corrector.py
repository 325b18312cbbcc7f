"""The `cerebellar_corrector` section of config/<arm>.yaml, shared by the node and the experiment.

    cerebellar_corrector:
      ros__parameters:
        enabled: true
        cameras: [overhead]
        cerebellum: {variant: bipolar_best, neurons: 100, kappa: [0.1], delta_hat: 0.01, ...}
        movement: {duration_s: 0.5, settle_timeout_s: 3.0, rest_frames: 3}
        max_iterations: 100
        ...
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from softarm_control.learning.cerebellum import CerebellumConfig
from softarm_control.learning.movement import MovementConfig
from softarm_control.params.common import check_cameras
from softarm_core.config import ConfigError, load_arm_node_config

NODE_NAME = 'cerebellar_corrector'


@dataclass
class CerebellarCorrectorConfig:
    arm: str = 'planar'
    enabled: bool = True             # at start; service cerebellar_corrector/enable switches
    cameras: list[str] = field(default_factory=lambda: ['overhead'])   # order of r
    cerebellum: CerebellumConfig = field(default_factory=CerebellumConfig)
    movement: MovementConfig = field(default_factory=MovementConfig)
    max_iterations: int = 100        # practice movements per task before giving up
    wrist_joint: str = ''            # '' = the first joint named wrist*
    memory_file: str = ''            # map file (.npz) holding the task memory; '' = none
    workspace_extent_px: float = 0.0  # delta-hat's reference in the images (px); 0 = from
    #                                   the memory file
    workspace_extent_m: float = 0.0   # stereo: > 0 measures delta between triangulated
    #                                   points (m) against this extent instead
    stiffness_kpa: float = 400.0     # softarm: total pressure per joint (pressure_command);
    #                                   must equal the arm's (softarm_sim pneumatics, drive)
    max_kpa: float = 500.0           # softarm: valve limit
    control_rate_hz: float = 100.0   # points q per second while a movement runs
    hold_rate_hz: float = 20.0       # repeat the last command this often per wall second
    #                                   between movements, so a drive's watchdog (200 ms of
    #                                   wall time) sees a live controller at any sim pace;
    #                                   counted from the last command sent (none repeated
    #                                   while they come faster); 0 = only when it changes
    skip_settle_frames: bool = True  # before each rest's command, camera/skip_settle: the
    #                                   simulator renders no frame while the arm settles
    #                                   (none of them is used); a real camera ignores it

    def validate(self) -> None:
        check_cameras(self.cameras)
        if self.max_iterations < 1:
            raise ConfigError(f'max_iterations: {self.max_iterations} must be >= 1')
        for key in ('workspace_extent_px', 'workspace_extent_m'):
            if getattr(self, key) < 0:
                raise ConfigError(f'{key}: {getattr(self, key)} must be >= 0')
        if not 0 < self.stiffness_kpa <= 2 * self.max_kpa:
            raise ConfigError(f'stiffness_kpa: {self.stiffness_kpa} must be in (0, 2 * max_kpa]')
        if self.control_rate_hz <= 0:
            raise ConfigError(f'control_rate_hz: {self.control_rate_hz} must be > 0')
        if self.hold_rate_hz < 0:
            raise ConfigError(f'hold_rate_hz: {self.hold_rate_hz} must be >= 0')
        self.cerebellum.validate()
        self.movement.validate()


def load_corrector_config(arm: str, path: str | Path | None = None) -> CerebellarCorrectorConfig:
    """The corrector config of `arm` from config/<arm>.yaml (or `path`), validated."""
    return load_arm_node_config(CerebellarCorrectorConfig, arm, NODE_NAME, path)
