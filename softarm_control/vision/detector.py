"""Colored (or ArUco) markers in an rgb8 frame -> sub-pixel image points (pure OpenCV).

Pixel coordinates follow the contract (`softarm_sim.cameras`): (u, v) = (column, row) with
(0, 0) the centre of the top-left pixel.

Color markers, per object, in two passes so that a 640x480 frame costs a few ms:
1. Candidates: HSV threshold of a frame subsampled by `downscale` (nearest pixel, so the
   colors stay pure), external contours, coarse area limits.
2. Refinement on the full-resolution region of each candidate: HSV threshold, the outer
   contour filled (a ring target or a specular hole becomes a solid silhouette), then
   area, roundness and image-border checks, then the sub-pixel point from a soft
   silhouette: weight 1 inside the eroded silhouette and, on the one-pixel band around its
   edge, the pixel's coverage estimated from its chroma (max - min channel), which is linear
   in the covered fraction when the marker is blended with a grey or black background
   (antialiasing). Two ways to get the point from it (`centroid`):
   - `ellipse` (default): the sub-pixel edge (coverage 0.5 along radial profiles) and a
     robust ellipse fit that drops edge points off the ellipse. A link in front of a marker
     cuts a notch out of its silhouette; moments move with the notch, the fit does not.
     Spheres project to ellipses, rings seen obliquely too, so an ellipse, not a circle.
   - `moments`: the first moment of the soft silhouette (best when nothing occludes).

Which blob is the object when several pass (the rule): the one with the largest
area x roundness. Markers are the largest round blobs of their color by design; smaller or
less round look-alikes lose. The confidence (0, 1] is roundness x the share of edge points
on the fitted ellipse (`ellipse` method) x the winner's share of the accepted area, so an
ambiguous scene reports a low confidence instead of a guess that looks certain. A blob that
touches the image border is cut off (its centroid would be biased): not visible. Nothing is
remembered between frames, so nothing can be stale.

ArUco markers (real rigs): an object given a marker id is found with `cv2.aruco.ArucoDetector`
instead of by color; its point is the intersection of the marker's diagonals (the projective
image of the marker's centre).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from softarm_core.config import ConfigError
from softarm_msgs.names import OBJECTS

HUE_MAX = 180  # OpenCV 8-bit hue is 0..179


@dataclass
class ColorRange:
    """An HSV box in OpenCV units (h 0..179, s and v 0..255). h_min > h_max wraps through 0."""

    h_min: int = 0
    h_max: int = 10
    s_min: int = 100
    s_max: int = 255
    v_min: int = 60
    v_max: int = 255

    def validate(self) -> None:
        for name in ('h_min', 'h_max'):
            if not 0 <= getattr(self, name) < HUE_MAX:
                raise ConfigError(f'{name}: {getattr(self, name)} must be in 0..{HUE_MAX - 1}')
        for lo, hi in (('s_min', 's_max'), ('v_min', 'v_max')):
            a, b = getattr(self, lo), getattr(self, hi)
            if not 0 <= a <= b <= 255:
                raise ConfigError(f'{lo}, {hi}: {a}, {b} must satisfy 0 <= {lo} <= {hi} <= 255')

    def boxes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """One or two (lower, upper) uint8 HSV bounds for cv2.inRange."""
        ranges = [(self.h_min, self.h_max)] if self.h_min <= self.h_max \
            else [(self.h_min, HUE_MAX - 1), (0, self.h_max)]
        return [(np.array([h0, self.s_min, self.v_min], np.uint8),
                 np.array([h1, self.s_max, self.v_max], np.uint8)) for h0, h1 in ranges]


# One class per marker so that each has its own defaults: `config.from_params` builds a
# nested dataclass from its class defaults (a field's default_factory is not consulted).
@dataclass
class TargetColor(ColorRange):
    """The simulator's target ring: red, hue wrapping through 0."""

    h_min: int = 170
    h_max: int = 10


@dataclass
class HandColor(ColorRange):
    """The hand marker: green (hue 60)."""

    h_min: int = 45
    h_max: int = 75


@dataclass
class WristColor(ColorRange):
    """The wrist marker: blue (hue 120)."""

    h_min: int = 105
    h_max: int = 135


@dataclass
class ArucoConfig:
    """ArUco markers instead of colors, per object (id -1 = find that object by color)."""

    dictionary: str = 'DICT_4X4_50'
    target_id: int = -1
    hand_id: int = -1
    wrist_id: int = -1

    def ids(self) -> dict[str, int]:
        return {obj: getattr(self, f'{obj}_id') for obj in OBJECTS if getattr(self, f'{obj}_id') >= 0}

    def validate(self) -> None:
        if self.ids() and not hasattr(cv2.aruco, self.dictionary):
            raise ConfigError(f'aruco.dictionary: {self.dictionary!r} is not a cv2.aruco '
                              'predefined dictionary (e.g. DICT_4X4_50)')
        ids = list(self.ids().values())
        if len(set(ids)) != len(ids):
            raise ConfigError(f'aruco: marker ids {self.ids()} must be distinct')


@dataclass
class DetectorConfig:
    """Defaults match the simulator's markers: target red, hand green, wrist blue."""

    target: TargetColor = field(default_factory=TargetColor)
    hand: HandColor = field(default_factory=HandColor)
    wrist: WristColor = field(default_factory=WristColor)
    min_area_px: float = 12.0       # silhouette area limits at full resolution
    max_area_px: float = 40000.0
    min_roundness: float = 0.55     # area / area of the minimum enclosing circle (disc = 1)
    downscale: int = 2              # candidate search on every n-th pixel
    max_candidates: int = 6         # per object, largest first
    centroid: Literal['ellipse', 'moments'] = 'ellipse'  # see the module docstring
    fit_tolerance_px: float = 0.6   # ellipse fit: edge points farther than this are outliers
    min_inliers: float = 0.5        # ellipse fit: least share of edge points on the ellipse
    aruco: ArucoConfig = field(default_factory=ArucoConfig)

    def validate(self) -> None:
        if not 0 < self.min_area_px < self.max_area_px:
            raise ConfigError(f'min_area_px, max_area_px: {self.min_area_px}, {self.max_area_px} '
                              'must satisfy 0 < min < max')
        if not 0.0 <= self.min_roundness <= 1.0:
            raise ConfigError(f'min_roundness: {self.min_roundness} must be in [0, 1]')
        if not 1 <= self.downscale <= 8:
            raise ConfigError(f'downscale: {self.downscale} must be in 1..8')
        if self.max_candidates < 1:
            raise ConfigError(f'max_candidates: {self.max_candidates} must be >= 1')
        if self.fit_tolerance_px <= 0 or not 0 < self.min_inliers <= 1:
            raise ConfigError(f'fit_tolerance_px, min_inliers: {self.fit_tolerance_px}, '
                              f'{self.min_inliers} must be > 0 and in (0, 1]')
        for obj in OBJECTS:
            getattr(self, obj).validate()
        self.aruco.validate()


@dataclass(frozen=True)
class Detection:
    """One object found in one frame."""

    uv: np.ndarray      # (2,) sub-pixel (u, v)
    area: float         # px^2 (soft silhouette)
    radius: float       # px, of the minimum enclosing circle
    confidence: float   # (0, 1]
    roundness: float    # area / enclosing-circle area


class FrameError(ValueError):
    """The frame is not an (H, W, 3) uint8 image."""


def check_frame(rgb: np.ndarray) -> np.ndarray:
    """rgb as a contiguous (H, W, 3) uint8 array, or FrameError saying what is wrong."""
    arr = np.asarray(rgb)
    if arr.dtype != np.uint8 or arr.ndim != 3 or arr.shape[2] != 3:
        raise FrameError(f'frame: expected HxWx3 uint8, got shape {arr.shape} {arr.dtype}')
    if arr.shape[0] < 8 or arr.shape[1] < 8:
        raise FrameError(f'frame: {arr.shape[1]}x{arr.shape[0]} is too small (>= 8x8)')
    return np.ascontiguousarray(arr)


def _in_range(hsv: np.ndarray, color: ColorRange) -> np.ndarray:
    boxes = color.boxes()
    mask = cv2.inRange(hsv, *boxes[0])
    for lo, hi in boxes[1:]:
        mask |= cv2.inRange(hsv, lo, hi)
    return mask


_KERNEL = np.ones((3, 3), np.uint8)


class MarkerDetector:
    """Finds the configured objects in rgb8 frames; stateless between frames."""

    def __init__(self, config: DetectorConfig | None = None) -> None:
        self.config = config or DetectorConfig()
        self.config.validate()
        self._aruco_ids = self.config.aruco.ids()
        self._aruco = None
        if self._aruco_ids:
            dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.config.aruco.dictionary))
            self._aruco = cv2.aruco.ArucoDetector(dictionary, cv2.aruco.DetectorParameters())

    def detect(self, rgb: np.ndarray, objects: tuple[str, ...] = OBJECTS) -> dict[str, Detection | None]:
        """rgb (H, W, 3) uint8 -> {object: Detection or None (not visible)}."""
        frame = check_frame(rgb)
        out: dict[str, Detection | None] = {}
        color_objects = [o for o in objects if o not in self._aruco_ids]
        if color_objects:
            s = self.config.downscale
            # Nearest-pixel subsampling (pixel (s*i, s*j)): colors stay pure, no blending.
            small = frame if s == 1 else cv2.resize(frame, (frame.shape[1] // s, frame.shape[0] // s),
                                                    interpolation=cv2.INTER_NEAREST)
            hsv_small = cv2.cvtColor(small, cv2.COLOR_RGB2HSV)
            for obj in color_objects:
                out[obj] = self._detect_color(frame, hsv_small, getattr(self.config, obj))
        if len(color_objects) < len(objects):
            out.update(self._detect_aruco(frame, [o for o in objects if o in self._aruco_ids]))
        return {o: out[o] for o in objects}

    # --- color markers -----------------------------------------------------------------------

    def _detect_color(self, frame: np.ndarray, hsv_small: np.ndarray,
                      color: ColorRange) -> Detection | None:
        cfg = self.config
        s = cfg.downscale
        # External contours, not connected components: several times faster on sparse masks.
        contours, _ = cv2.findContours(_in_range(hsv_small, color), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            return None
        # Pixel count of a blob from its outline (area inside the pixel-centre polygon plus
        # half a pixel along it); coarse limits only, subsampling changes small blobs a lot.
        area_full = np.array([cv2.contourArea(c) + cv2.arcLength(c, True) / 2 + 1
                              for c in contours]) * (s * s)
        keep = np.flatnonzero((area_full >= 0.25 * cfg.min_area_px) & (area_full <= 4.0 * cfg.max_area_px))
        if keep.size == 0:
            return None
        keep = keep[np.argsort(-area_full[keep])][:cfg.max_candidates]
        boxes = [cv2.boundingRect(contours[i]) for i in keep]
        h, w = frame.shape[:2]
        found = [d for d in (self._refine(frame, color, box, s, w, h) for box in boxes) if d is not None]
        if not found:
            return None
        scores = np.array([d.area * d.roundness for d in found])
        best = found[int(np.argmax(scores))]
        share = best.area / sum(d.area for d in found)
        return Detection(best.uv, best.area, best.radius, best.confidence * share, best.roundness)

    def _refine(self, frame: np.ndarray, color: ColorRange, box: tuple[int, int, int, int],
                s: int, w: int, h: int) -> Detection | None:
        """box: (left, top, width, height) of a candidate in the subsampled frame."""
        cfg = self.config
        margin = s + 2  # the subsampled box can miss up to s-1 pixels, plus the soft band
        bx, by, bw, bh = box
        x0, y0 = max(0, bx * s - margin), max(0, by * s - margin)
        x1, y1 = min(w, (bx + bw) * s + margin), min(h, (by + bh) * s + margin)
        roi = frame[y0:y1, x0:x1]
        mask = _in_range(cv2.cvtColor(roi, cv2.COLOR_RGB2HSV), color)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            return None
        contour = max(contours, key=cv2.contourArea)
        pts = contour.reshape(-1, 2)
        # Cut off by the image border (or by the ROI edge, i.e. larger than we looked at).
        if (pts[:, 0].min() + x0 <= 0 or pts[:, 1].min() + y0 <= 0
                or pts[:, 0].max() + x0 >= w - 1 or pts[:, 1].max() + y0 >= h - 1
                or pts[:, 0].min() == 0 and x0 > 0 or pts[:, 1].min() == 0 and y0 > 0
                or pts[:, 0].max() == x1 - x0 - 1 and x1 < w or pts[:, 1].max() == y1 - y0 - 1 and y1 < h):
            return None
        # The ellipse fit rejects edge points off the ellipse, so it may fill the convex hull:
        # a ring target partly covered (the hand passing over it) opens into a C whose own
        # outline would hold only the ring's pixels. Moments have no such defence.
        shape = cv2.convexHull(contour) if cfg.centroid == 'ellipse' else contour
        filled = np.zeros_like(mask)
        cv2.drawContours(filled, [shape], -1, 255, thickness=cv2.FILLED)
        binary_area = float(cv2.countNonZero(filled))
        if not cfg.min_area_px <= binary_area <= cfg.max_area_px:
            return None
        _, r = cv2.minEnclosingCircle(contour)
        # The contour runs through boundary pixel centres: the silhouette reaches 0.5 px further.
        roundness = min(1.0, binary_area / (np.pi * (r + 0.5) ** 2))
        if roundness < cfg.min_roundness:
            return None
        weights = self._soft_weights(roi, filled, mask)
        total = float(weights.sum())
        if total <= 0:
            return None
        ys, xs = np.indices(weights.shape, dtype=np.float64)
        centre = np.array([(weights * xs).sum(), (weights * ys).sum()]) / total
        confidence = roundness
        if cfg.centroid == 'ellipse':
            fit = fit_ellipse_centre(weights, pts.astype(np.float64), centre,
                                     cfg.fit_tolerance_px, cfg.min_inliers)
            if fit is None:
                return None
            centre, inliers = fit
            confidence = roundness * inliers
        return Detection(centre + (x0, y0), total, float(r + 0.5), confidence, roundness)

    @staticmethod
    def _soft_weights(roi: np.ndarray, filled: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """(h, w) float weights: 1 inside, chroma-estimated coverage on the edge band."""
        inner = cv2.erode(filled, _KERNEL)
        band = cv2.dilate(filled, _KERNEL) > inner
        rgb = roi.astype(np.int16)
        chroma = (rgb.max(axis=2) - rgb.min(axis=2)).astype(np.float64)
        ref_pixels = chroma[(inner > 0) & (mask > 0)]
        if ref_pixels.size == 0:
            ref_pixels = chroma[mask > 0]
        ref = float(np.median(ref_pixels)) if ref_pixels.size else 0.0
        weights = (inner > 0).astype(np.float64)
        if ref > 0:
            # Band pixels count by coverage; only those whose hue could be a blend of the
            # marker (inside the color's mask, or below its saturation threshold) -- a
            # neighbour of another color must not pull the centroid.
            hue_ok = _hue_matches(roi, mask)
            cover = np.clip(chroma / ref, 0.0, 1.0)
            weights[band] = np.where(hue_ok[band], cover[band], 0.0)
        return weights

    # --- ArUco markers -----------------------------------------------------------------------

    def _detect_aruco(self, frame: np.ndarray, objects: list[str]) -> dict[str, Detection | None]:
        gray = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
        corners, ids, _ = self._aruco.detectMarkers(gray)
        by_id: dict[int, list[np.ndarray]] = {}
        for c, i in zip(corners, [] if ids is None else ids.ravel()):
            by_id.setdefault(int(i), []).append(c.reshape(4, 2).astype(np.float64))
        out: dict[str, Detection | None] = {}
        for obj in objects:
            quads = by_id.get(self._aruco_ids[obj], [])
            if not quads:
                out[obj] = None
                continue
            areas = [abs(cv2.contourArea(q.astype(np.float32))) for q in quads]
            best = int(np.argmax(areas))
            q = quads[best]
            uv = _diagonal_intersection(q)
            r = float(np.max(np.linalg.norm(q - uv, axis=1)))
            out[obj] = Detection(uv, areas[best], r, areas[best] / sum(areas), 1.0)
        return out


_PROFILE = np.arange(-2.5, 2.51, 0.25)  # px along each edge point's radial direction


def fit_ellipse_centre(coverage: np.ndarray, contour: np.ndarray, centre: np.ndarray,
                       tolerance_px: float, min_inliers: float,
                       iterations: int = 3) -> tuple[np.ndarray, float] | None:
    """Centre of the ellipse through the silhouette's sub-pixel edge, robust to occluders.

    coverage (h, w) in [0, 1]; contour (N, 2) boundary pixel centres (x, y); centre (2,) a
    first guess. Each edge point moves along its radial direction to where the coverage
    crosses 0.5 (bilinear samples, linear interpolation); an ellipse is fitted to them and
    refitted without the points farther than `tolerance_px` (a link in front of a marker
    cuts a notch whose edge lies inside the ellipse). Returns (centre (2,), inlier share),
    or None when too few points lie on the ellipse or they cover too little of it.
    """
    d = contour - centre
    dist = np.linalg.norm(d, axis=1)
    keep = dist > 0.5
    if keep.sum() < 8:
        return None
    pts, n = contour[keep], d[keep] / dist[keep, None]
    samples = pts[:, None, :] + _PROFILE[None, :, None] * n[:, None, :]   # (N, T, 2)
    vals = cv2.remap(coverage.astype(np.float32), samples[..., 0].astype(np.float32),
                     samples[..., 1].astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=0.0)      # (N, T)
    above = vals >= 0.5
    # The outermost inside -> outside transition of each profile.
    outward = above[:, :-1] & ~above[:, 1:]
    has = outward.any(axis=1)
    k = outward.shape[1] - 1 - np.argmax(outward[:, ::-1], axis=1)
    rows = np.arange(len(vals))
    a, b = vals[rows, k], vals[rows, k + 1]
    t = _PROFILE[k] + (a - 0.5) / np.where(a > b, a - b, 1.0) * (_PROFILE[1] - _PROFILE[0])
    edge = (pts + t[:, None] * n)[has]
    if len(edge) < 8:
        return None
    # Start from the smallest circle around the edge: an occluder removes a part of the
    # silhouette but (for less than half of it) leaves that circle in place; perspective
    # stretches a sphere's image by up to ~15 % off-axis, hence the loose first tolerance.
    (cx, cy), r = cv2.minEnclosingCircle(edge.astype(np.float32))
    res = np.linalg.norm(edge - (cx, cy), axis=1) - r
    inlier = np.abs(res) <= max(tolerance_px, 0.15 * r)
    for _ in range(iterations):
        if inlier.sum() < 6:
            return None
        (cx, cy), (w, h), angle = cv2.fitEllipse(edge[inlier].astype(np.float32))
        if not (np.isfinite([cx, cy, w, h]).all() and w > 0 and h > 0):
            return None
        res = _ellipse_residual(edge, np.array([cx, cy]), w / 2, h / 2, np.deg2rad(angle))
        new = np.abs(res) <= tolerance_px
        if np.array_equal(new, inlier):
            break
        inlier = new
    share = float(inlier.mean())
    # The inliers must go round the ellipse: a short arc fits many ellipses.
    ang = np.arctan2(*(edge[inlier] - (cx, cy)).T[::-1])
    sectors = np.unique(((ang + np.pi) / (2 * np.pi) * 12).astype(int) % 12).size
    if share < min_inliers or sectors < 8:
        return None
    return np.array([cx, cy]), share


def _ellipse_residual(pts: np.ndarray, c: np.ndarray, a: float, b: float,
                      theta: float) -> np.ndarray:
    """(N,) approximate signed distance of pts (N, 2) to an ellipse (outside > 0)."""
    ct, st = np.cos(theta), np.sin(theta)
    p = pts - c
    x, y = p[:, 0] * ct + p[:, 1] * st, -p[:, 0] * st + p[:, 1] * ct
    rho = np.sqrt((x / a) ** 2 + (y / b) ** 2)
    # Radial scaling: distance along the ray from the centre to the ellipse.
    return (rho - 1.0) * np.hypot(x, y) / np.maximum(rho, 1e-12)


def _hue_matches(roi: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(h, w) bool: the pixel is in the color's mask, or its dominant channel is the marker's.

    A marker blended with grey keeps its dominant channel (the hue moves little) while its
    saturation drops below the mask's threshold; such pixels are edge coverage.
    """
    dominant = roi.argmax(axis=2)
    sel = mask > 0
    if not sel.any():
        return sel
    marker_channel = np.bincount(dominant[sel], minlength=3).argmax()
    return sel | (dominant == marker_channel)


def _diagonal_intersection(q: np.ndarray) -> np.ndarray:
    """q: (4, 2) corners in order -> (2,) intersection of the diagonals 0-2 and 1-3."""
    d1, d2 = q[2] - q[0], q[3] - q[1]
    a = np.array([d1, -d2]).T
    try:
        t = np.linalg.solve(a, q[1] - q[0])[0]
    except np.linalg.LinAlgError:
        return q.mean(axis=0)
    return q[0] + t * d1
