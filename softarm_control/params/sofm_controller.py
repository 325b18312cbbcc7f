"""The `sofm_controller` section of config/<arm>.yaml, shared by the node and the experiment.

    sofm_controller:
      ros__parameters:
        map: {lattice: [20, 20], theta_weight: 0.3, llm: false, ...}   # MapConfig
        cameras: [overhead]
        ...
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from softarm_control.learning.sofm import MapConfig
from softarm_control.params.common import check_cameras
from softarm_core.config import ConfigError, load_arm_node_config, require_positive

NODE_NAME = 'sofm_controller'


@dataclass
class SofmControllerConfig:
    arm: str = 'planar'
    map: MapConfig = field(default_factory=MapConfig)
    cameras: list[str] = field(default_factory=lambda: ['overhead'])  # order of r
    mode: Literal['babble', 'reach'] = 'reach'   # at start; service set_babble switches
    map_file: str = ''              # save / load services; loaded at start if it exists
    babble_seed: int = 1
    direct_output: bool = False     # also publish on joint_command (testing without corrector)
    settle_velocity: float = 0.02   # rad/s: settled when every joint is slower ...
    settle_hold_s: float = 0.1      # ... for this long (node clock: sim time if use_sim_time)
    settle_timeout_s: float = 3.0   # then learn anyway from where the arm is
    # hand pixels of every camera after settling (node clock), or after camera/captured
    # (wall s, with the trigger), else skip
    observe_timeout_s: float = 1.0
    # babble with the camera trigger (camera/trigger) when a simulator subscribes it: the
    # frames of the state at rest, no settle detection here (the simulator runs through the
    # movement); their wait is in wall time, then the trigger is sent again, then skipped
    use_trigger: bool = True
    trigger_timeout_s: float = 2.0  # wall s
    # with the trigger: the next babbling command goes out once the previous capture came,
    # its pixels still to come (the simulator settles and renders while the detector works)
    babble_ahead: bool = True
    progress_every: int = 100       # babbling steps between log lines
    lattice_period_s: float = 0.5   # camera/<cam>/lattice_px at most this often (node clock),
                                    # while the map changes; 0 = never
    autosave_every: int = 0         # babbling steps between saves to map_file (with the
                                    # session, for resuming); 0 = never
    # corrected reach (service set_corrected; needs map.llm): up to `corrections` visually
    # guided corrections, until |r_target - r_hand| <= correction_tolerance (r: normalized
    # pixels); a target frame farther than target_tolerance from the current target is new
    corrected: bool = False
    corrections: int = 3
    correction_tolerance: float = 0.0
    # the last correction is viewed too, and the reach goes back to the command seen closest
    # to the target when a correction made it worse (learning.reaching.CorrectedReach)
    correction_keep_best: bool = True
    # one A per reach, refined by each viewed correction's own movement (Broyden; see
    # learning.reaching.CorrectedReach), instead of the map's A_c at every correction
    correction_secant: bool = False
    target_tolerance: float = 0.005

    def validate(self) -> None:
        check_cameras(self.cameras)
        require_positive(self, ('settle_velocity', 'settle_hold_s', 'settle_timeout_s',
                                'observe_timeout_s', 'trigger_timeout_s'))
        if self.progress_every < 1:
            raise ConfigError(f'progress_every: {self.progress_every} must be >= 1')
        if self.lattice_period_s < 0:
            raise ConfigError(f'lattice_period_s: {self.lattice_period_s} must be >= 0 (0 = never)')
        if self.autosave_every < 0:
            raise ConfigError(f'autosave_every: {self.autosave_every} must be >= 0')
        if self.corrections < 0:
            raise ConfigError(f'corrections: {self.corrections} must be >= 0')
        for key in ('correction_tolerance', 'target_tolerance'):
            if not getattr(self, key) >= 0:
                raise ConfigError(f'{key}: {getattr(self, key)} must be >= 0')


def load_controller_config(arm: str, path: str | Path | None = None) -> SofmControllerConfig:
    """The controller config of `arm` from config/<arm>.yaml (or `path`), validated."""
    return load_arm_node_config(SofmControllerConfig, arm, NODE_NAME, path)
