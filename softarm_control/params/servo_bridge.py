"""The `servo_bridge` section of config/hardware.yaml: the servo bridge node's parameters.

The same dataclass configures the ROS-free bridge logic (`softarm_control.drive.bridge`) and
the in-process bridged arm (`softarm_control.drive.bridged_arm`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softarm_core.config import ConfigError, require_positive
from softarm_core.drive_calibration import DriveCalibration

NODE_NAME = 'servo_bridge'


@dataclass
class ServoBridgeConfig:
    """Parameters of the `servo_bridge` node (config/hardware.yaml, section servo_bridge)."""

    arm: str = 'softarm'                            # shared key (`/**`): the arm behind the drive
    port: str = '/dev/ttyUSB0'                      # serial device (or the emulator's link)
    baud: int = 460800
    calibration_file: str = 'drive_calibration.yaml'  # relative: in the package's config/
    min_kpa: float = 0.0                            # commands below are rejected
    max_kpa: float = 300.0                          # commands above are rejected
    watchdog_timeout_s: float = 0.2                 # vent when no valid command for this long
    safe_vent_kpa: float = 0.0                      # every chamber's pressure when venting
    heartbeat_period_s: float = 0.1
    status_period_s: float = 0.5                    # READ_STATUS polling (fault flags)
    link_timeout_s: float = 0.25                    # no encoder frame for this long: stalled
    reopen_after_s: float = 2.0                     # SYNCING this long: close and reopen
    reconnect_min_s: float = 0.1
    reconnect_max_s: float = 2.0
    velocity_window_s: float = 0.2                  # velocities: least-squares slope over
                                                    # this much drive time (noisy encoders)
    diagnostics_period_s: float = 1.0
    warn_throttle_s: float = 1.0                    # rejected-command warnings at most this often
    first_move_kpa_s: float = 0.0                   # after every vent the first movement is
                                                    # slewed at most this fast per chamber
                                                    # (0 = off; config/hardware.yaml: on)
    dry_run: bool = False                           # never send SET_PRESSURES: log what would go
                                                    # (VENT, heartbeats, encoders as usual)
    dry_run_print_s: float = 0.1                    # dry-run: one log line at most this often

    def validate(self) -> None:
        if self.baud <= 0:
            raise ConfigError(f'baud: {self.baud} must be > 0')
        if not self.min_kpa < self.max_kpa:
            raise ConfigError(f'min_kpa ({self.min_kpa}) must be < max_kpa ({self.max_kpa})')
        if not self.min_kpa <= self.safe_vent_kpa <= self.max_kpa:
            raise ConfigError(f'safe_vent_kpa: {self.safe_vent_kpa} is outside '
                              f'[min_kpa, max_kpa] = [{self.min_kpa}, {self.max_kpa}]')
        require_positive(self, ('watchdog_timeout_s', 'heartbeat_period_s', 'status_period_s',
                                'link_timeout_s', 'reopen_after_s', 'reconnect_min_s',
                                'reconnect_max_s', 'diagnostics_period_s'))
        for key in ('velocity_window_s', 'warn_throttle_s', 'first_move_kpa_s', 'dry_run_print_s'):
            if not getattr(self, key) >= 0:
                raise ConfigError(f'{key}: {getattr(self, key)} must be >= 0')
        if self.reconnect_max_s < self.reconnect_min_s:
            raise ConfigError('reconnect_max_s must be >= reconnect_min_s')

    def check_calibration(self, cal: DriveCalibration) -> None:
        """The configured limits must be expressible in the drive's units."""
        if self.min_kpa < cal.min_kpa or self.max_kpa > cal.max_kpa:
            raise ConfigError(f'min_kpa/max_kpa [{self.min_kpa}, {self.max_kpa}] exceed what the '
                              f'calibration can express [{cal.min_kpa:.1f}, {cal.max_kpa:.1f}] kPa')
        vent = cal.kpa_to_units(np.full((cal.n_joints, 2), self.safe_vent_kpa))
        if (vent != vent[0, 0]).any():
            # VENT carries one level for every chamber: it must mean the same pressure in all.
            raise ConfigError(f'safe_vent_kpa: {self.safe_vent_kpa} kPa is a different drive '
                              f'level per joint with this calibration ({vent[:, 0].tolist()}); '
                              'use 0 or a calibration with equal scales')
