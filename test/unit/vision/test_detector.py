"""The marker detector on synthetic frames: sub-pixel accuracy, rejection rules, decoys, ArUco."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from softarm_control.vision.detector import ArucoConfig, DetectorConfig, FrameError, MarkerDetector
from softarm_core.config import ConfigError, from_params

SHIFT = 8  # cv2 drawing with 8 fractional bits: sub-pixel centres and radii
COLORS = {'target': (255, 0, 0), 'hand': (0, 255, 0), 'wrist': (0, 0, 255)}
GREY = 107


def blank(w: int = 640, h: int = 480) -> np.ndarray:
    return np.full((h, w, 3), GREY, np.uint8)


def disc(img: np.ndarray, centre, radius: float, color) -> None:
    """Antialiased disc at a sub-pixel centre (pixel-index coordinates, as the detector)."""
    c = tuple(int(round(x * 2 ** SHIFT)) for x in centre)
    cv2.circle(img, c, int(round(radius * 2 ** SHIFT)), color, -1, cv2.LINE_AA, SHIFT)


def ring(img: np.ndarray, centre, radius: float, thickness: int, color) -> None:
    c = tuple(int(round(x * 2 ** SHIFT)) for x in centre)
    cv2.circle(img, c, int(round(radius * 2 ** SHIFT)), color, thickness, cv2.LINE_AA, SHIFT)


def test_subpixel_centroids_of_antialiased_discs():
    rng = np.random.default_rng(3)
    det = MarkerDetector()
    errors = []
    for _ in range(60):
        img = blank()
        truth = {}
        # Three non-overlapping discs of random sub-pixel centre and radius.
        for k, (obj, color) in enumerate(COLORS.items()):
            centre = rng.uniform([40 + 200 * k, 40], [200 + 200 * k, 440])
            disc(img, centre, rng.uniform(3.0, 20.0), color)
            truth[obj] = centre
        found = det.detect(img)
        for obj, centre in truth.items():
            assert found[obj] is not None, obj
            errors.append(np.linalg.norm(found[obj].uv - centre))
    errors = np.array(errors)
    assert np.median(errors) <= 0.3 and np.percentile(errors, 95) <= 1.0, \
        (np.median(errors), np.percentile(errors, 95))
    # Sub-pixel means better than the pixel grid can quantize (a binary centroid of small
    # discs is off by ~0.1 px); this would fail for an integer or binary-mask centroid.
    assert np.median(errors) < 0.05


def test_ellipse_fit_ignores_an_occluding_link_moments_do_not():
    rng = np.random.default_rng(5)
    errors = {'ellipse': [], 'moments': []}
    for _ in range(20):
        img = blank()
        centre = rng.uniform(100, 380, 2)
        disc(img, centre, 10.0, COLORS['wrist'])
        # A grey link, 5 px wide, crossing the marker off its centre (as links do in 3-D).
        angle = rng.uniform(0, np.pi)
        offset = rng.uniform(9.0, 11.0)
        n = np.array([np.cos(angle), np.sin(angle)])
        p = centre + offset * n
        t = np.array([-n[1], n[0]]) * 40
        cv2.line(img, tuple(int(v) for v in p - t), tuple(int(v) for v in p + t), (200, 200, 200), 5,
                 cv2.LINE_AA)
        for method in errors:
            d = MarkerDetector(DetectorConfig(centroid=method)).detect(img)['wrist']
            errors[method].append(np.inf if d is None else np.linalg.norm(d.uv - centre))
    assert np.median(errors['ellipse']) < 0.3, errors['ellipse']
    assert np.median(errors['moments']) > 1.0, errors['moments']


def test_nothing_there_is_not_visible():
    found = MarkerDetector().detect(blank())
    assert found == {'target': None, 'hand': None, 'wrist': None}


def test_ring_target_with_hand_inside_it():
    img = blank()
    ring(img, (300.3, 200.7), 18.0, 4, COLORS['target'])
    disc(img, (303.1, 198.2), 6.0, COLORS['hand'])
    found = MarkerDetector().detect(img)
    assert np.linalg.norm(found['target'].uv - (300.3, 200.7)) < 0.3
    assert np.linalg.norm(found['hand'].uv - (303.1, 198.2)) < 0.3


def test_ring_target_partly_covered_by_the_hand():
    rng = np.random.default_rng(9)
    errors = []
    for _ in range(10):
        img = blank()
        centre = rng.uniform(100, 380, 2)
        ring(img, centre, 18.0, 4, COLORS['target'])
        angle = rng.uniform(0, 2 * np.pi)   # the hand marker over the ring's edge
        disc(img, centre + 18.0 * np.array([np.cos(angle), np.sin(angle)]), 6.0, COLORS['hand'])
        d = MarkerDetector().detect(img)['target']
        errors.append(np.inf if d is None else np.linalg.norm(d.uv - centre))
    assert np.median(errors) < 0.3 and max(errors) < 1.0, errors


@pytest.mark.parametrize('where', ['left', 'top', 'right', 'bottom'])
def test_blob_cut_by_the_image_border_is_not_visible(where):
    centre = {'left': (3.0, 240.0), 'top': (320.0, 2.5), 'right': (637.5, 240.0),
              'bottom': (320.0, 478.0)}[where]
    img = blank()
    disc(img, centre, 10.0, COLORS['hand'])
    assert MarkerDetector().detect(img)['hand'] is None


def test_size_and_roundness_limits():
    cfg = DetectorConfig(min_area_px=30.0, max_area_px=2000.0)
    det = MarkerDetector(cfg)
    img = blank()
    disc(img, (100.0, 100.0), 2.0, COLORS['hand'])             # area ~13 < 30
    disc(img, (300.0, 240.0), 40.0, COLORS['target'])          # area ~5000 > 2000
    cv2.rectangle(img, (400, 100), (560, 108), COLORS['wrist'], -1)  # a bar: not round
    assert det.detect(img) == {'target': None, 'hand': None, 'wrist': None}


def test_decoys_do_not_fool_it():
    rng = np.random.default_rng(7)
    det = MarkerDetector()
    for _ in range(10):
        img = blank()
        truth = {obj: rng.uniform([60, 60], [580, 420]) for obj in COLORS}

        def away(size: int) -> tuple[int, int]:
            """A random point whose decoy of extent `size` cannot touch a marker."""
            while True:
                p = rng.integers(10, [630, 470])
                if all(np.linalg.norm(p - c) > size + 20 for c in truth.values()):
                    return int(p[0]), int(p[1])

        # Decoys of every marker color: bars, squares, specks, a ring arc, a smaller round
        # look-alike; and discs of other hues (orange, cyan, magenta, yellow).
        for color in COLORS.values():
            x, y = away(70)
            cv2.line(img, (x, y), (x + 60, y + 25), color, 4)
            x, y = away(15)
            cv2.rectangle(img, (x, y), (x + 10, y + 10), color, -1)
            for _ in range(5):
                cv2.circle(img, away(2), 1, color, -1)
            cv2.ellipse(img, away(30), (25, 25), 0, 0, 120, color, 3)
            disc(img, away(6), 5.0, color)
        for color in ((255, 140, 0), (0, 255, 255), (255, 0, 255), (255, 255, 0)):
            disc(img, away(10), 9.0, color)
        for obj, color in COLORS.items():
            disc(img, truth[obj], 11.0, color)
        found = det.detect(img)
        for obj, centre in truth.items():
            d = found[obj]
            assert d is not None, obj
            assert np.linalg.norm(d.uv - centre) < 0.3, (obj, d.uv, centre)
            assert 0 < d.confidence <= 1


def test_several_equal_candidates_lower_the_confidence():
    det = MarkerDetector()
    one, two = blank(), blank()
    disc(one, (200.0, 200.0), 10.0, COLORS['hand'])
    disc(two, (200.0, 200.0), 10.0, COLORS['hand'])
    disc(two, (400.0, 300.0), 10.0, COLORS['hand'])
    c1, c2 = det.detect(one)['hand'].confidence, det.detect(two)['hand'].confidence
    assert c1 > 0.8 and c2 < 0.6 * c1


def test_downscale_does_not_lose_small_markers_or_accuracy():
    img = blank()
    disc(img, (123.4, 321.6), 3.0, COLORS['wrist'])
    for s in (1, 2, 3, 4):
        d = MarkerDetector(DetectorConfig(downscale=s)).detect(img)['wrist']
        assert d is not None and np.linalg.norm(d.uv - (123.4, 321.6)) < 0.3, s


@pytest.mark.parametrize('frame, match', [
    (np.zeros((480, 640), np.uint8), 'HxWx3'),
    (np.zeros((480, 640, 3), np.float32), 'HxWx3'),
    (np.zeros((480, 640, 4), np.uint8), 'HxWx3'),
    (np.zeros((0, 640, 3), np.uint8), 'too small'),
    (np.zeros((4, 4, 3), np.uint8), 'too small'),
])
def test_bad_frames_are_rejected(frame, match):
    with pytest.raises(FrameError, match=match):
        MarkerDetector().detect(frame)


def test_odd_sizes_and_non_contiguous_frames_work():
    img = blank(641, 363)
    disc(img, (320.25, 181.75), 8.0, COLORS['target'])
    d = MarkerDetector().detect(img[:, ::-1][:, ::-1])['target']
    assert np.linalg.norm(d.uv - (320.25, 181.75)) < 0.3


def test_config_from_params_and_its_errors():
    cfg = from_params(DetectorConfig, {'hand.h_min': 40, 'hand.h_max': 80, 'min_area_px': 20})
    assert (cfg.hand.h_min, cfg.hand.h_max, cfg.min_area_px) == (40, 80, 20.0)
    # Every key left out keeps the default of its marker, as DetectorConfig() has them.
    assert from_params(DetectorConfig, {}) == DetectorConfig()
    assert (cfg.target.h_min, cfg.target.h_max, cfg.wrist.h_min) == (170, 10, 105)
    with pytest.raises(ConfigError, match='h_min'):
        from_params(DetectorConfig, {'target.h_min': 200})
    with pytest.raises(ConfigError, match='s_min'):
        from_params(DetectorConfig, {'wrist.s_min': 250, 'wrist.s_max': 100})
    with pytest.raises(ConfigError, match='downscale'):
        from_params(DetectorConfig, {'downscale': 0})
    with pytest.raises(ConfigError, match='unknown'):
        from_params(DetectorConfig, {'hand.hue': 3})
    with pytest.raises(ConfigError, match='dictionary'):
        from_params(DetectorConfig, {'aruco.hand_id': 3, 'aruco.dictionary': 'DICT_NOPE'})


def test_red_hue_wraps_through_zero():
    img = blank()
    disc(img, (100.0, 100.0), 8.0, (255, 0, 40))   # hue ~177
    disc(img, (300.0, 100.0), 8.0, (255, 40, 0))   # hue ~5
    cfg = DetectorConfig()
    assert len(cfg.target.boxes()) == 2
    img2 = blank()
    disc(img2, (300.0, 100.0), 8.0, (255, 40, 0))
    assert MarkerDetector(cfg).detect(img2)['target'] is not None
    # Both are red: two equal candidates, so one wins with the lower (shared) confidence.
    assert MarkerDetector(cfg).detect(img)['target'].confidence < 0.6


def test_aruco_marker_centre():
    dictionary = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    tile = cv2.aruco.generateImageMarker(dictionary, 7, 60)
    tile = np.pad(tile, 15, constant_values=255)               # quiet zone
    # A perspective warp so the centre is not the corners' mean.
    src = np.float32([[0, 0], [89, 0], [89, 89], [0, 89]])
    dst = np.float32([[200, 150], [300, 160], [310, 250], [190, 240]])
    h = cv2.getPerspectiveTransform(src, dst)
    warped = cv2.warpPerspective(cv2.cvtColor(tile, cv2.COLOR_GRAY2RGB), h, (640, 480),
                                 borderValue=(GREY, GREY, GREY))
    centre = cv2.perspectiveTransform(np.float32([[[44.5, 44.5]]]), h).reshape(2)
    det = MarkerDetector(DetectorConfig(aruco=ArucoConfig(hand_id=7, target_id=9)))
    found = det.detect(warped)
    assert found['target'] is None and found['wrist'] is None
    assert np.linalg.norm(found['hand'].uv - centre) < 1.0
