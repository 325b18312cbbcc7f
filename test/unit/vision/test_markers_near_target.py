"""The rendered hand and target near each other: neither marker's detection is biased.

The reach converges in pixels, so a detection bias that appears only when the hand is at
the target is an error the practice cannot see: a ring that touched the hand's image cut
the hand's outline, and the stereo pair saw the hand 0.5 px off in disparity (millimetres
in depth) exactly when it had arrived. Detections are compared with the projection of the
ground-truth points (marker sphere centre, ring centre) through each camera's model.
"""

import numpy as np
import pytest

from softarm_control.vision.rendered_observer import RenderedObserver
from softarm_sim.arms import load_arm_config, make_arm

POSTURES = 8
OFFSETS_MM = (0.0, 5.0, 10.0)   # hand to target: where a reach ends
FAR_MM = 300.0                  # the target well away from the hand: the reference


def _errors(name: str) -> dict[str, np.ndarray]:
    """Detected - projected px (uL, vL, uR, vR), each (POSTURES * len(OFFSETS_MM), 4).

    Keys: `hand` and `target` (target near the hand), `hand_far` (the same postures with the
    target FAR_MM away).
    """
    arm = make_arm(name, load_arm_config(name))
    try:
        cams = [arm.camera(c) for c in arm.camera_names]
        observer = RenderedObserver()
        rng = np.random.default_rng(5)
        out: dict[str, list[np.ndarray]] = {'hand': [], 'target': [], 'hand_far': []}

        def error(obj: str) -> np.ndarray:
            dets = observer.detections(arm)[obj]
            assert all(det is not None for det in dets), f'{name}: {obj} not seen'
            truth = arm.marker_positions()[obj]
            return np.concatenate([det.uv - cam.project(truth[None])[0][0]
                                   for det, cam in zip(dets, cams)])

        for _ in range(POSTURES):
            arm.apply_motor(rng.uniform(0.0, 1.0, arm.n_motors))
            arm.settle()
            hand = arm.marker_positions()['hand']
            for off in OFFSETS_MM:
                d = rng.normal(size=3)
                arm.place_target(hand + d * off / 1000.0 / np.linalg.norm(d))
                out['hand'].append(error('hand'))
                out['target'].append(error('target'))
                # Straight down, below the hand: in view, away from the arm's links.
                arm.place_target(hand + (0.0, 0.0, -FAR_MM / 1000.0))
                out['hand_far'].append(error('hand'))
        return {k: np.array(v) for k, v in out.items()}
    finally:
        arm.close()


@pytest.mark.parametrize('name', ['softarm', 'limb3d'])
def test_hand_and_target_detected_without_bias_when_the_hand_is_at_the_target(name):
    e = _errors(name)
    # The target near the hand changes nothing in the hand's detection. The old scene (hand
    # 3.3 cm inside a ring of inner radius 3.6 cm) moved it by (-0.10, 0.09, 0.23, 0.10) px (tried).
    change = (e['hand'] - e['hand_far']).mean(axis=0)
    assert np.abs(change).max() < 0.1, f'{name}: hand moved {change.round(3)} px by the target'
    assert np.abs(e["hand"] - e["hand_far"]).max() < 0.2, f'{name}: worst hand change'
    # What the reach converges on: hand minus target, against the truth. What is left is the
    # ring's own perspective (a circle seen obliquely), about 0.1 px.
    relative = (e['hand'] - e['target']).mean(axis=0)
    assert np.abs(relative).max() < 0.2, f'{name}: hand - target bias {relative.round(3)} px'
