"""The `viewer` section of a parameter file (all optional: the defaults serve localhost).

    viewer:
      ros__parameters:
        port: 8765              # ws://127.0.0.1:8765 (0 = any free port, logged)
        image_rate_hz: 10.0
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from softarm_core.config import ConfigError

NODE_NAME = 'viewer'


@dataclass
class ViewerConfig:
    arm: str = 'planar'                 # shared key (`/**`)
    host: str = '127.0.0.1'             # where the WebSocket listens (localhost only by default)
    port: int = 8765                    # Foxglove's default; 0 = any free port
    image_rate_hz: float = 10.0         # frames forwarded per camera and wall second, at most
    transforms_rate_hz: float = 30.0    # joint_states / transforms per wall second, at most
    reach_rate_hz: float = 10.0         # reach error updates per wall second, at most
    jpeg_quality: int = 80              # of the forwarded frames, 1..100
    # sim/* ground truth, visual/* (triangulated by a stereo detector), or auto: sim/* once
    # the simulator is heard, visual/* until then (the real arm)
    reach_source: Literal['auto', 'sim', 'visual'] = 'auto'
    discovery_period_s: float = 1.0     # wall s between looks for new cameras in the graph

    def validate(self) -> None:
        if not 0 <= self.port <= 65535:
            raise ConfigError(f'port: {self.port} is not a TCP port (0..65535, 0 = any free one)')
        for key in ('image_rate_hz', 'transforms_rate_hz', 'reach_rate_hz', 'discovery_period_s'):
            if not getattr(self, key) > 0:
                raise ConfigError(f'{key}: {getattr(self, key)} must be > 0')
        if not 1 <= self.jpeg_quality <= 100:
            raise ConfigError(f'jpeg_quality: {self.jpeg_quality} must be in 1..100')
