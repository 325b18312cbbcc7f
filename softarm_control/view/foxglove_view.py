"""The live view: the graph's state as Foxglove channels on a local WebSocket server.

Pure (numpy, OpenCV, foxglove-sdk; no rclpy): `FoxgloveView` takes arrays and stamps, turns
them into Foxglove's own schemas and logs them on its channels, so the `viewer` node (and any
in-process loop) only feeds it. Open Foxglove (app or web), "Open connection" ->
"Foxglove WebSocket" -> ws://127.0.0.1:<port>.

Channels (every timestamp is the graph's stamp, sim time in simulation):

| topic | schema | what |
|---|---|---|
| /camera/<cam>/image | foxglove.CompressedImage (jpeg) | the camera frames |
| /camera/<cam>/detections | foxglove.ImageAnnotations | target / hand / wrist pixel centroids |
| /camera/<cam>/lattice | foxglove.ImageAnnotations | the map's neurons w_j^r on the image, lattice edges |
| /tf | foxglove.FrameTransforms | every URDF joint's transform at the newest joint_states |
| /robot | foxglove.SceneUpdate | the URDF's visuals, one entity per link (frame-locked) |
| /joint_states | foxglove.JointStates | joint names, angles, velocities |
| /ground_truth | foxglove.SceneUpdate | target and hand points in `world` |
| /reach | JSON (softarm.Reach) | the reach error per target as the run goes |

Pixels: the graph's pixel coordinates have their origin at the centre of the top-left pixel
(OpenCV, the intrinsics' c = (size - 1) / 2); Foxglove's at its top-left corner: + 0.5.
Rates: frames, transforms and the reach error are forwarded at most at the configured wall
rates (the arm publishes joint_states at 250 Hz; a browser needs far fewer).
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import cv2
import foxglove
import foxglove.messages as fm
import numpy as np
from foxglove.channels import (
    CompressedImageChannel,
    FrameTransformsChannel,
    ImageAnnotationsChannel,
    JointStatesChannel,
    SceneUpdateChannel,
)

from softarm_control.ros.throttled import Throttle  # plain Python, no rclpy
from softarm_control.view.reach_tracker import ReachTracker
from softarm_core.config import ConfigError
from softarm_core.urdf import UrdfModel, Visual, matrix_to_quaternion

PIXEL_ORIGIN_SHIFT = 0.5   # graph pixel (centre of pixel 0 = 0) -> Foxglove (corner = 0)
OBJECT_COLOURS = {'target': (1.0, 0.1, 0.1, 1.0), 'hand': (0.1, 1.0, 0.1, 1.0),
                  'wrist': (0.2, 0.4, 1.0, 1.0)}
LATTICE_COLOUR = (1.0, 0.85, 0.0, 0.9)
REACH_SCHEMA = {
    'title': 'softarm.Reach',
    'type': 'object',
    'properties': {
        'target_index': {'type': 'integer', 'description': 'targets seen so far - 1'},
        'error_mm': {'type': 'number', 'description': '|hand - target| now, mm'},
        'final_errors_mm': {'type': 'array', 'items': {'type': 'number'},
                            'description': 'per earlier target: the error when it moved on'},
        'target': {'type': 'array', 'items': {'type': 'number'}},
        'hand': {'type': 'array', 'items': {'type': 'number'}},
    },
}


@dataclass
class ViewRates:
    """Most messages per wall second and channel (per camera for images)."""

    image_hz: float = 10.0
    transforms_hz: float = 30.0
    reach_hz: float = 10.0
    robot_period_s: float = 1.0    # the robot's geometry again, for clients that join later


def timestamp(stamp_ns: int) -> fm.Timestamp:
    """Foxglove's timestamp of `stamp_ns` >= 0 (unsigned seconds: ValueError before 1970)."""
    if stamp_ns < 0:
        raise ValueError(f'stamp {stamp_ns} ns is before 1970')
    return fm.Timestamp(sec=int(stamp_ns // 1_000_000_000), nsec=int(stamp_ns % 1_000_000_000))


def _colour(rgba: Sequence[float]) -> fm.Color:
    return fm.Color(r=float(rgba[0]), g=float(rgba[1]), b=float(rgba[2]), a=float(rgba[3]))


def _vector_quaternion(matrix: np.ndarray) -> tuple[fm.Vector3, fm.Quaternion]:
    """Translation and rotation of a pose (4, 4)."""
    x, y, z, w = matrix_to_quaternion(matrix[:3, :3])
    p = matrix[:3, 3]
    return (fm.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            fm.Quaternion(x=float(x), y=float(y), z=float(z), w=float(w)))


def _pose(matrix: np.ndarray) -> fm.Pose:
    position, orientation = _vector_quaternion(matrix)
    return fm.Pose(position=position, orientation=orientation)


def _point2(uv: Sequence[float]) -> fm.Point2:
    return fm.Point2(x=float(uv[0]) + PIXEL_ORIGIN_SHIFT, y=float(uv[1]) + PIXEL_ORIGIN_SHIFT)


# --- conversions (pure functions: arrays in, Foxglove messages out) -------------------------

def image_message(rgb: np.ndarray, stamp_ns: int, frame_id: str,
                  jpeg_quality: int = 80) -> fm.CompressedImage:
    """rgb (H, W, 3) uint8 -> a JPEG CompressedImage."""
    ok, data = cv2.imencode('.jpg', cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR),
                            [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)])
    if not ok:
        raise ValueError(f'cannot JPEG-encode an image of shape {rgb.shape}')
    return fm.CompressedImage(timestamp=timestamp(stamp_ns), frame_id=frame_id,
                              data=data.tobytes(), format='jpeg')


def detections_message(pixels: Mapping[str, np.ndarray], stamp_ns: int,
                       diameter_px: float = 18.0) -> fm.ImageAnnotations:
    """{object: uv (2,) px} -> a labelled circle per detected object."""
    circles, texts = [], []
    for obj, uv in pixels.items():
        colour = _colour(OBJECT_COLOURS.get(obj, (1.0, 1.0, 1.0, 1.0)))
        circles.append(fm.CircleAnnotation(timestamp=timestamp(stamp_ns), position=_point2(uv),
                                           diameter=diameter_px, thickness=2.0,
                                           outline_color=colour,
                                           fill_color=fm.Color(r=0, g=0, b=0, a=0)))
        texts.append(fm.TextAnnotation(timestamp=timestamp(stamp_ns),
                                       position=_point2(np.asarray(uv) + [diameter_px / 2 + 2, 0]),
                                       text=obj, font_size=12.0, text_color=colour,
                                       background_color=fm.Color(r=0, g=0, b=0, a=0.5)))
    return fm.ImageAnnotations(timestamp=timestamp(stamp_ns), circles=circles, texts=texts)


def lattice_edges(shape: tuple[int, ...]) -> np.ndarray:
    """(E, 2) flat indices of lattice neighbours (one step along one axis), C order."""
    index = np.arange(int(np.prod(shape))).reshape(shape)
    edges = []
    for axis in range(len(shape)):
        a = np.moveaxis(index, axis, 0)
        edges.append(np.stack([a[:-1].ravel(), a[1:].ravel()], axis=1))
    return np.concatenate(edges) if edges else np.zeros((0, 2), dtype=int)


def lattice_message(grid_px: np.ndarray, stamp_ns: int) -> fm.ImageAnnotations:
    """grid_px (*lattice, 2) px: each neuron's w_j^r on the image -> points and the lattice's
    edges (a line between neighbouring neurons), so the map is seen unfolding."""
    shape = grid_px.shape[:-1]
    flat = np.asarray(grid_px, dtype=np.float64).reshape(-1, 2)
    colour = _colour(LATTICE_COLOUR)
    edges = lattice_edges(shape)
    lines = fm.PointsAnnotation(timestamp=timestamp(stamp_ns), type=fm.PointsAnnotationType.LineList,
                                points=[_point2(flat[i]) for i in edges.ravel()],
                                outline_color=_colour((*LATTICE_COLOUR[:3], 0.5)), thickness=1.0)
    points = fm.PointsAnnotation(timestamp=timestamp(stamp_ns), type=fm.PointsAnnotationType.Points,
                                 points=[_point2(p) for p in flat], outline_color=colour,
                                 thickness=3.0)
    return fm.ImageAnnotations(timestamp=timestamp(stamp_ns), points=[lines, points])


def transforms_message(model: UrdfModel, positions: Mapping[str, float],
                       stamp_ns: int) -> fm.FrameTransforms:
    """Every URDF joint's transform (parent -> child) at `positions` (joint -> rad)."""
    out = []
    for joint, local in model.joint_transforms(positions):
        translation, rotation = _vector_quaternion(local)
        out.append(fm.FrameTransform(timestamp=timestamp(stamp_ns), parent_frame_id=joint.parent,
                                     child_frame_id=joint.child, translation=translation,
                                     rotation=rotation))
    return fm.FrameTransforms(transforms=out)


def _primitive(visual: Visual) -> tuple[str, object]:
    pose, colour = _pose(visual.origin), _colour(visual.rgba)
    if visual.kind == 'sphere':
        d = 2 * visual.size[0]
        return 'spheres', fm.SpherePrimitive(pose=pose, size=fm.Vector3(x=d, y=d, z=d), color=colour)
    if visual.kind == 'cylinder':
        d, length = 2 * visual.size[0], visual.size[1]
        return 'cylinders', fm.CylinderPrimitive(pose=pose, size=fm.Vector3(x=d, y=d, z=length),
                                                 bottom_scale=1.0, top_scale=1.0, color=colour)
    x, y, z = visual.size
    return 'cubes', fm.CubePrimitive(pose=pose, size=fm.Vector3(x=x, y=y, z=z), color=colour)


def robot_message(model: UrdfModel, stamp_ns: int) -> fm.SceneUpdate:
    """The URDF's visuals: one entity per link, in the link's frame (moved by /tf)."""
    by_link: dict[str, dict[str, list]] = {}
    for visual in model.visuals:
        kind, primitive = _primitive(visual)
        by_link.setdefault(visual.link, {}).setdefault(kind, []).append(primitive)
    entities = [fm.SceneEntity(timestamp=timestamp(stamp_ns), frame_id=link, id=f'{model.name}/{link}',
                               frame_locked=True, **primitives)
                for link, primitives in by_link.items()]
    return fm.SceneUpdate(entities=entities)


def ground_truth_message(points: Mapping[str, np.ndarray], frame_id: str,
                         stamp_ns: int, diameter_m: float = 0.03) -> fm.SceneUpdate:
    """{object: xyz (3,) m} -> a sphere each, in `frame_id`."""
    spheres = [fm.SpherePrimitive(
        pose=_pose(np.block([[np.eye(3), np.asarray(xyz, dtype=np.float64)[:, None]],
                             [np.zeros((1, 3)), np.ones((1, 1))]])),
        size=fm.Vector3(x=diameter_m, y=diameter_m, z=diameter_m),
        color=_colour(OBJECT_COLOURS.get(obj, (1.0, 1.0, 1.0, 1.0)))) for obj, xyz in points.items()]
    return fm.SceneUpdate(entities=[fm.SceneEntity(timestamp=timestamp(stamp_ns), frame_id=frame_id,
                                                   id='ground_truth', spheres=spheres)])


def joint_states_message(names: Sequence[str], position: np.ndarray, velocity: np.ndarray,
                         stamp_ns: int) -> fm.JointStates:
    return fm.JointStates(timestamp=timestamp(stamp_ns), joints=[
        fm.JointState(name=n, position=float(p), velocity=float(v))
        for n, p, v in zip(names, position, velocity)])


# --- the view ---------------------------------------------------------------------------------

class FoxgloveView:
    """A WebSocket server on `host:port` (0 = any free port, see `port`) and its channels.

    Thread-safe: the `show_*` methods may be called from any callback thread.
    """

    def __init__(self, host: str = '127.0.0.1', port: int = 8765, rates: ViewRates | None = None,
                 jpeg_quality: int = 80, world_frame: str = 'world',
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.rates = rates or ViewRates()
        self.jpeg_quality = jpeg_quality
        self.world_frame = world_frame
        self._lock = threading.Lock()
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name='softarm_control', host=host, port=port,
                                                 context=self._context)
        except RuntimeError as exc:
            raise ConfigError(f'port: cannot serve the view on {host}:{port}: {exc}') from None
        self.host = host
        ctx = self._context
        self._images: dict[str, CompressedImageChannel] = {}
        self._detections: dict[str, ImageAnnotationsChannel] = {}
        self._lattices: dict[str, ImageAnnotationsChannel] = {}
        self._tf = FrameTransformsChannel('/tf', context=ctx)
        self._robot = SceneUpdateChannel('/robot', context=ctx)
        self._truth = SceneUpdateChannel('/ground_truth', context=ctx)
        self._joints = JointStatesChannel('/joint_states', context=ctx)
        self._reach_channel = foxglove.Channel('/reach', schema=foxglove.Schema(
            name='softarm.Reach', encoding='jsonschema', data=json.dumps(REACH_SCHEMA).encode()),
            message_encoding='json', context=ctx)
        self._image_throttle = Throttle(1.0 / self.rates.image_hz, clock)
        self._tf_throttle = Throttle(1.0 / self.rates.transforms_hz, clock)
        self._reach_throttle = Throttle(1.0 / self.rates.reach_hz, clock)
        self._robot_throttle = Throttle(self.rates.robot_period_s, clock)
        self._model: UrdfModel | None = None
        self._latest_stamp = 0
        self._last_image_stamp: dict[str, int] = {}
        self._pixels: dict[str, dict[str, tuple[np.ndarray, int]]] = {}
        self.reach = ReachTracker()

    @property
    def port(self) -> int:
        return int(self._server.port)

    @property
    def url(self) -> str:
        return f'ws://{self.host}:{self.port}'

    def _camera_channels(self, cam: str) -> None:
        if cam not in self._images:
            ctx = self._context
            self._images[cam] = CompressedImageChannel(f'/camera/{cam}/image', context=ctx)
            self._detections[cam] = ImageAnnotationsChannel(f'/camera/{cam}/detections', context=ctx)
            self._lattices[cam] = ImageAnnotationsChannel(f'/camera/{cam}/lattice', context=ctx)

    # --- inputs ---------------------------------------------------------------------------

    def set_robot(self, model: UrdfModel) -> None:
        """The arm to draw (from robot_description)."""
        with self._lock:
            self._model = model
        self._robot.log(robot_message(model, self._latest_stamp))

    def show_image(self, cam: str, rgb: np.ndarray, stamp_ns: int, frame_id: str) -> bool:
        """A camera frame (H, W, 3) rgb8; False if dropped by the rate limit or no client."""
        with self._lock:
            self._camera_channels(cam)
            channel = self._images[cam]
            self._last_image_stamp[cam] = stamp_ns
            if not channel.has_sinks() or not self._image_throttle.due(cam):
                return False
        channel.log(image_message(rgb, stamp_ns, frame_id, self.jpeg_quality))
        return True

    def show_detection(self, cam: str, obj: str, uv: np.ndarray, stamp_ns: int) -> None:
        """One object's pixel centroid (2,) px in camera `cam`: the camera's detections of
        that image stamp go out again with it (the last one of a frame holds them all)."""
        with self._lock:
            self._camera_channels(cam)
            latest = self._pixels.setdefault(cam, {})
            latest[obj] = (np.asarray(uv, dtype=np.float64), stamp_ns)
            current = {o: p for o, (p, s) in latest.items() if s == stamp_ns}
            channel = self._detections[cam]
        channel.log(detections_message(current, stamp_ns))

    def show_lattice(self, cam: str, grid_px: np.ndarray, stamp_ns: int) -> None:
        """The map's visual prototypes in camera `cam`, (*lattice, 2) px."""
        with self._lock:
            self._camera_channels(cam)
            channel = self._lattices[cam]
            stamp = max(stamp_ns, self._last_image_stamp.get(cam, 0))
        channel.log(lattice_message(grid_px, stamp))

    def show_joints(self, names: Sequence[str], position: np.ndarray, velocity: np.ndarray,
                    stamp_ns: int) -> bool:
        """Joint angles (m,) rad; the arm's transforms follow. False if rate-limited."""
        with self._lock:
            self._latest_stamp = max(self._latest_stamp, stamp_ns)
            if not self._tf_throttle.due('joints'):
                return False
            model = self._model
            again = model is not None and self._robot_throttle.due('robot')
        self._joints.log(joint_states_message(names, position, velocity, stamp_ns))
        if model is not None:
            self._tf.log(transforms_message(model, dict(zip(names, position)), stamp_ns))
            if again:
                self._robot.log(robot_message(model, stamp_ns))
        return True

    def show_points(self, target: np.ndarray, hand: np.ndarray, stamp_ns: int) -> None:
        """Target and hand (3,) m in the world frame (ground truth, or triangulated)."""
        with self._lock:
            state = self.reach.update(target, hand)
            if not self._reach_throttle.due('reach'):
                return
        self._truth.log(ground_truth_message({'target': target, 'hand': hand}, self.world_frame,
                                             stamp_ns))
        self._reach_channel.log(state.as_json())

    def close(self) -> None:
        self._server.stop()
