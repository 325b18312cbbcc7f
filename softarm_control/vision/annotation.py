"""Detections drawn on a frame for a person to watch (pure OpenCV)."""

from __future__ import annotations

from collections.abc import Mapping

import cv2
import numpy as np

from softarm_control.vision.detector import Detection

#: drawing color per object (RGB): the complement of its marker, so it stays visible.
COLORS = {'target': (0, 255, 255), 'hand': (255, 0, 255), 'wrist': (255, 255, 0)}
_SHIFT = 4  # fractional bits: draw at the sub-pixel point


def annotate(rgb: np.ndarray, detections: Mapping[str, Detection | None]) -> np.ndarray:
    """A copy of rgb (H, W, 3) uint8 with each detection's circle, centre cross and label;
    objects not visible are listed in the top-left corner."""
    out = np.array(rgb, dtype=np.uint8, copy=True)
    missing = []
    for obj, d in detections.items():
        if d is None:
            missing.append(obj)
            continue
        color = COLORS.get(obj, (255, 255, 255))
        c = tuple(int(round(x * (1 << _SHIFT))) for x in d.uv)
        cv2.circle(out, c, int(round(d.radius * (1 << _SHIFT))), color, 1, cv2.LINE_AA, _SHIFT)
        u, v = (int(round(x)) for x in d.uv)
        cv2.line(out, (u - 4, v), (u + 4, v), color, 1)
        cv2.line(out, (u, v - 4), (u, v + 4), color, 1)
        cv2.putText(out, f'{obj} {d.uv[0]:.1f},{d.uv[1]:.1f} c{d.confidence:.2f}',
                    (u + int(d.radius) + 3, v - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.4, color, 1,
                    cv2.LINE_AA)
    if missing:
        cv2.putText(out, 'not visible: ' + ', '.join(missing), (5, 15),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return out
