"""The `target_detector` section of config/<arm>.yaml (node and in-process use alike).

    target_detector:
      ros__parameters:
        cameras: [left, right]
        annotate: false
        detector: {min_area_px: 12.0, hand: {h_min: 45, h_max: 75}, ...}   # DetectorConfig
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from softarm_control.params.common import check_cameras
from softarm_control.vision.detector import DetectorConfig
from softarm_core.config import ConfigError, load_arm_node_config, require_positive

NODE_NAME = 'target_detector'


@dataclass
class TargetDetectorConfig:
    arm: str = 'planar'
    cameras: list[str] = field(default_factory=lambda: ['overhead'])
    detector: DetectorConfig = field(default_factory=DetectorConfig)
    annotate: bool = False             # publish camera/<cam>/annotated
    min_confidence: float = 0.0        # weaker detections count as not visible
    camera_timeout_s: float = 2.0      # wall time without a frame (or camera_info) -> warn
    max_reprojection_px: float = 3.0   # a worse triangulation is a mismatch: not published
    sync_window: int = 4               # image stamps kept waiting for the other cameras
    opencv_threads: int = 1            # cv2.setNumThreads; small ROIs: threads cost more than they give

    def validate(self) -> None:
        check_cameras(self.cameras)
        if not 0.0 <= self.min_confidence <= 1.0:
            raise ConfigError(f'min_confidence: {self.min_confidence} must be in [0, 1]')
        require_positive(self, ('camera_timeout_s', 'max_reprojection_px'))
        if self.opencv_threads < 0:
            raise ConfigError(f'opencv_threads: {self.opencv_threads} must be >= 0 (0 = OpenCV default)')
        if self.sync_window < 1:
            raise ConfigError(f'sync_window: {self.sync_window} must be >= 1')


def load_detector_config(arm: str, path: str | Path | None = None) -> TargetDetectorConfig:
    """The target_detector config of `arm` from config/<arm>.yaml (or `path`), validated."""
    return load_arm_node_config(TargetDetectorConfig, arm, NODE_NAME, path)
