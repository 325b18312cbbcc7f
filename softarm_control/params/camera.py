"""The `camera` node's parameters (a real rig's camera; config/hardware.yaml).

    camera_left:                 # the node name (`-r __node:=camera_left`)
      ros__parameters:
        camera: left
        source: '0'
        calibration_file: left.yaml
"""

from __future__ import annotations

from dataclasses import dataclass

from softarm_core.config import ConfigError
from softarm_msgs import names

NODE_NAME = 'camera'
EMULATED = 'emulated'   # source: MuJoCo rendering of the emulated drive's arm
SYNCS = ('none', 'grid')


@dataclass
class CameraConfig:
    """Parameters of a `camera` node (config/hardware.yaml, one section per camera node)."""

    arm: str = 'softarm'          # shared key of every node (`/**`)
    camera: str = 'camera'        # the <cam> of the topics
    source: str = '0'             # a device index (digits), a video file / stream URL, or
                                  # `emulated` (MuJoCo rendering of the emulated drive's arm)
    scene_file: str = ''          # emulated: the emulator's --scene file
    calibration_file: str = ''    # ROS camera_calibration YAML; relative: in config/
    extrinsics_file: str = ''     # optical frame pose in world; relative: in config/
    rate_hz: float = 0.0          # 0: as the source delivers (a file: its own frame rate)
    sync: str = 'none'            # grid: read on the rig's shared wall-clock grid of rate_hz
                                  # and stamp each frame with its grid time, so the cameras'
                                  # frames of one grid point pair for stereo (a software
                                  # trigger); none: stamped with the node clock at capture
    loop: bool = False            # a video file starts over at its end
    width: int = 0                # requested from a device; 0 = its default
    height: int = 0
    frame_id: str = ''            # '' = <camera>_optical

    def validate(self) -> None:
        names.image_raw(self.camera)   # raises for a bad camera name
        if self.rate_hz < 0:
            raise ConfigError(f'rate_hz: {self.rate_hz} must be >= 0')
        if self.sync not in SYNCS:
            raise ConfigError(f'sync: {self.sync!r} is not one of {list(SYNCS)}')
        if self.sync == 'grid' and self.rate_hz <= 0:
            raise ConfigError('sync grid: rate_hz must be > 0 (the grid is 1 / rate_hz)')
        if self.width < 0 or self.height < 0:
            raise ConfigError(f'width, height: {self.width}, {self.height} must be >= 0')
        if self.source == EMULATED:
            if not self.scene_file:
                raise ConfigError('source emulated: scene_file must name the emulator\'s '
                                  '--scene file')
            if not (self.rate_hz > 0 and self.width > 0 and self.height > 0):
                raise ConfigError('source emulated: rate_hz, width and height must be > 0 '
                                  '(an emulated camera paces itself at rate_hz)')
