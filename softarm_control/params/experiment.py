"""The `experiment` section of config/<arm>.yaml: the experiment node's parameters.

The same dataclass configures the ROS-free procedure (`softarm_control.experiment.procedure`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from softarm_core.config import ConfigError, check_arm, require_positive

NODE_NAME = 'experiment'


@dataclass
class ExperimentConfig:
    """Parameters of the `experiment` node (section `experiment:` of config/<arm>.yaml)."""

    arm: str = 'planar'
    steps: int = 3000                 # babbling steps (motor commands of the map in babble mode)
    targets: int = 20                 # test targets, reached basic and then with practice
    seed: int = 1                     # seeds the test targets (stream 'targets')
    run_dir: str = ''                 # where results, plots (and the map) are written
    map_file: str = ''                # the map file sofm_controller saves to (for the plot)
    # 'all': every phase in one run; 'map': untrained, babble, basic (results.json gets the
    # workspace extents, pixels and metres, the corrector needs); 'practice': the cerebellar
    # stage on the targets of the results.json in run_dir (same seed), merged into it.
    stage: Literal['all', 'map', 'practice'] = 'all'
    # Continue the interrupted run in run_dir (stages all, map): the untrained baseline from
    # resume.json, babbling from the step the controller's map file was autosaved at (the
    # sofm_controller resumes from it itself), the workspace from babble_workspace.csv.
    resume: bool = False
    score_untrained: bool = True      # reach the targets once before babbling (baseline)
    corrected: bool = True            # stage 'corrected' after 'basic': the map's reach with
                                      # visually guided corrections (sofm_controller's K)
    corrected_timeout_s: float = 30.0 # sim s a corrected reach may take before it is scored
    settle_velocity: float = 0.02     # rad/s: settled when every joint is slower ...
    settle_hold_s: float = 0.2        # ... for this long, in message (sim) time
    reach_timeout_s: float = 10.0     # sim s a basic reach may take before it is scored anyway
    practice_timeout_s: float = 30.0  # sim s without a word from the corrector: give up
    target_tolerance_m: float = 1e-3  # sim/target must be this close to where we placed it
    service_timeout_s: float = 60.0   # wall s to wait for a service or the graph to come up
    # wall s a node the experiment depends on may be silent (simulated time not advancing, no
    # pixels, no command while one is due) before the experiment fails naming it; more than
    # a node's stall of a few s, which gets a warning after silence_warn_s
    stall_timeout_s: float = 30.0
    silence_warn_s: float = 2.0
    # 'sim': targets placed in the simulator, scored by its ground truth (sim/hand, sim/target);
    # 'cameras' (the real arm, softarm_control.experiment.camera_scoring): virtual targets
    # (observed hands of held-out random commands, given as target_px), scored by the
    # stereo cameras (visual/hand), wall-clock time from joint_states
    scoring: Literal['sim', 'cameras'] = 'sim'
    truth_scene_file: str = ''        # cameras + emulated drive: its --scene file, the ground
                                      # truth reported beside the camera scores
    min_wait_s: float = 3.0           # wall s a sim-time timeout lasts at least (frames come
                                      # at the renderer's pace however fast the sim runs)

    def validate(self) -> None:
        check_arm(self.arm)
        if self.steps < 1:
            raise ConfigError(f'steps: {self.steps} must be >= 1')
        if self.targets < 1:
            raise ConfigError(f'targets: {self.targets} must be >= 1')
        if not self.run_dir:
            raise ConfigError('run_dir: required (the directory results are written to)')
        require_positive(self, ('settle_velocity', 'settle_hold_s', 'reach_timeout_s',
                                'practice_timeout_s', 'corrected_timeout_s',
                                'target_tolerance_m', 'service_timeout_s', 'stall_timeout_s',
                                'min_wait_s', 'silence_warn_s'))
        if self.silence_warn_s >= self.stall_timeout_s:
            raise ConfigError(f'silence_warn_s: {self.silence_warn_s} must be less than '
                              f'stall_timeout_s ({self.stall_timeout_s})')
