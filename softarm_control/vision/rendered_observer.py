"""The camera in the loop: r from rendered frames and the marker detector (no ground truth).

`RenderedObserver` implements `softarm_control.vision.observation.Observer`: it renders every camera
of the arm (`arm.render(cam)`), runs `MarkerDetector` on each frame and returns the
normalized pixel coordinates concatenated over cameras (`observation.normalize_pixels`), or
None when the object is not visible in some camera.

Rendering is the expensive step (`python -m softarm_control.bench.sim` prints ms per frame),
so one render per camera serves all three objects of the same scene: the detections are
cached until the scene changes. The scene fingerprint is the simulated time and the markers'
world positions (a target moved with `place_target` changes the scene without advancing
time); it only decides when to render again, the observation itself comes from the pixels
alone.
"""

from __future__ import annotations

import numpy as np

from softarm_control.vision.detector import Detection, DetectorConfig, MarkerDetector
from softarm_control.vision.observation import normalize_pixels
from softarm_core.arm_api import Arm


class RenderedObserver:
    """Observer over rendered frames. min_confidence: detections below it count as not visible."""

    def __init__(self, config: DetectorConfig | None = None, min_confidence: float = 0.0) -> None:
        self.detector = MarkerDetector(config)
        self.min_confidence = float(min_confidence)
        self._key: tuple | None = None
        self._detections: list[dict[str, Detection | None]] = []
        self._sizes: list[tuple[int, int]] = []
        self.frames_rendered = 0

    def observe(self, arm: Arm, obj: str) -> np.ndarray | None:
        """r of `obj`, shape (2 * n_cameras,), or None if not visible in some camera."""
        self._update(arm)
        uvs = []
        for det in self._detections:
            d = det.get(obj)
            if d is None or d.confidence < self.min_confidence:
                return None
            uvs.append(d.uv)
        return normalize_pixels(np.array(uvs), self._sizes)

    def detections(self, arm: Arm) -> dict[str, list[Detection | None]]:
        """{object: [Detection or None per camera]} of the arm's current scene."""
        self._update(arm)
        return {obj: [det[obj] for det in self._detections] for obj in self._detections[0]} \
            if self._detections else {}

    def _update(self, arm: Arm) -> None:
        markers = arm.marker_positions()
        key = (id(arm), arm.time_ns, tuple(np.concatenate([markers[k] for k in sorted(markers)]).tolist()))
        if key == self._key:
            return
        self._detections, self._sizes = [], []
        for name in arm.camera_names:
            frame = arm.render(name)
            self.frames_rendered += 1
            self._detections.append(self.detector.detect(frame))
            self._sizes.append((frame.shape[1], frame.shape[0]))
        self._key = key
