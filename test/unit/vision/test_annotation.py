"""Annotated frames: drawn on a copy, at the detections, with the invisible ones listed."""

from __future__ import annotations

import numpy as np

from softarm_control.vision.annotation import COLORS, annotate
from softarm_control.vision.detector import Detection


def test_draws_on_a_copy_at_the_detection_and_lists_the_missing():
    rgb = np.full((120, 160, 3), 50, np.uint8)
    d = Detection(uv=np.array([80.3, 60.6]), area=300.0, radius=10.0, confidence=0.9, roundness=0.9)
    out = annotate(rgb, {'hand': d, 'target': None})
    assert (rgb == 50).all(), 'the input frame must not be drawn on'
    assert out.shape == rgb.shape and out.dtype == np.uint8
    changed = np.argwhere((out != 50).any(axis=2))
    # The circle of radius 10 around the detection, in the hand's annotation color.
    ring = np.abs(np.hypot(changed[:, 1] - 80.3, changed[:, 0] - 60.6) - 10.0) < 1.0
    assert ring.sum() > 40
    assert (out[60, 72:89] == COLORS['hand']).all(axis=1).any()    # the centre cross
    assert (out[:20] != 50).any(), 'the "not visible: target" line at the top'
    assert (annotate(rgb, {'hand': None, 'target': None, 'wrist': None})[:20] != 50).any()
    untouched = annotate(rgb, {})
    assert (untouched == rgb).all()
