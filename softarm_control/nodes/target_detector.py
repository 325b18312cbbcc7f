"""`target_detector`: camera frames -> marker pixels and, when calibrated, world points.

    target_detector --ros-args --params-file config/<arm>.yaml

Per configured camera it subscribes `camera/<cam>/image_raw`, `camera/<cam>/camera_info` and
the latched `camera/<cam>/pose`, and publishes `camera/<cam>/<object>_px` (x=u, y=v, z=0;
the image's stamp) for every object visible in the frame, and the annotated frame on
`camera/<cam>/annotated` if `annotate`. A camera with camera_info and pose is calibrated;
detections of calibrated cameras with equal image stamps are triangulated into
`visual/<object>` (frame `world`, that stamp). An object not visible gets no message (never
a stale point). Bad frames, missing calibration and silent cameras give throttled warnings.

Transport: a 640x480 rgb8 frame (921,600 bytes) is larger than Fast DDS's default
shared-memory segment (512 KiB); best effort over the UDP fallback loses most frames
(`python -m softarm_control.bench.detector` measures both transports). The publisher's
profile decides; `config/fastdds.xml` fixes it (the simulator and this node,
for its annotated frames, select it themselves unless a profile is set already).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import cv2
import numpy as np
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import Image

from softarm_control.params.target_detector import NODE_NAME, TargetDetectorConfig
from softarm_control.ros.camera_info import CameraInfoCache
from softarm_control.ros.runtime import declare_config, health, qos_profile, run
from softarm_control.ros.throttled import ThrottledWarnings
from softarm_control.vision.annotation import annotate
from softarm_control.vision.detector import Detection, FrameError, MarkerDetector
from softarm_control.vision.frame_sync import StampMatcher
from softarm_control.vision.stereo import CalibratedCamera, triangulate
from softarm_msgs import convert, names, qos
from softarm_msgs.errors import MessageError


@dataclass
class CameraState:
    """What the node knows of one camera."""

    name: str
    k: np.ndarray | None = None
    distortion: np.ndarray | None = None
    size: tuple[int, int] | None = None        # (width, height) of camera_info
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    last_frame: float | None = None             # monotonic s
    silent: bool = False                        # reported as stopped

    def calibrated(self) -> CalibratedCamera | None:
        if self.k is None or self.position is None:
            return None
        return CalibratedCamera(self.k, self.position, self.rotation, self.distortion)


@dataclass(frozen=True)
class FrameDetections:
    camera: CalibratedCamera
    detections: dict[str, Detection | None]


class TargetDetectorNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.cfg = declare_config(self, TargetDetectorConfig)
        if self.cfg.opencv_threads > 0:
            cv2.setNumThreads(self.cfg.opencv_threads)
        self.detector = MarkerDetector(self.cfg.detector)
        self.matcher: StampMatcher[FrameDetections] = StampMatcher(self.cfg.sync_window)
        self.cams = {name: CameraState(name) for name in self.cfg.cameras}
        self._started = time.monotonic()
        self._paired = self._started       # wall s of the newest complete stereo group
        self._dropped_seen = 0
        self._triangulated: set[str] = set()   # objects with a world point so far
        self._warnings = ThrottledWarnings(self.get_logger())
        image_qos, state_qos = qos_profile(qos.IMAGE), qos_profile(qos.STATE)
        self._px_pubs = {(cam, obj): health(self).publisher(PointStamped, names.pixel_point(cam, obj),
                                                           state_qos)
                         for cam in self.cams for obj in names.OBJECTS}
        self._visual_pubs = {obj: health(self).publisher(PointStamped, names.visual_point(obj), state_qos)
                             for obj in names.OBJECTS}
        self._annotated_pubs = {cam: health(self).publisher(Image, names.annotated_image(cam), image_qos)
                                for cam in self.cams} if self.cfg.annotate else {}
        for cam in self.cams:
            self.create_subscription(Image, names.image_raw(cam),
                                     lambda m, c=cam: self._on_image(c, m), image_qos)
            self.create_subscription(PoseStamped, names.camera_pose(cam),
                                     lambda m, c=cam: self._on_pose(c, m), qos_profile(qos.LATCHED))
        self._infos = CameraInfoCache(self, list(self.cams), self._warnings, self._on_info)
        # Camera health is judged in wall time: with use_sim_time a paused clock must not
        # hide a dead camera, nor make a live one look dead.
        self.create_timer(min(1.0, self.cfg.camera_timeout_s / 2), self._check_cameras,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'detecting {list(names.OBJECTS)} in cameras {self.cfg.cameras}'
                               f'{" (annotated)" if self.cfg.annotate else ""}')


    # --- messages in -----------------------------------------------------------------------

    def _on_image(self, cam: str, msg: Image) -> None:
        state = self.cams[cam]
        now = time.monotonic()
        state.last_frame = now
        if state.silent:
            state.silent = False
            self.get_logger().info(f'camera {cam}: frames again')
        try:
            rgb = convert.image_from_msg(msg)
            stamp = convert.valid_stamp_ns(msg.header.stamp, 'image.header.stamp')
            detections = self.detector.detect(rgb)
        except (MessageError, FrameError) as exc:
            # One warning per camera and kind of fault (the field the message names).
            self._warnings.warn(f'frame:{cam}:{str(exc).split(":")[0]}',
                                f'camera {cam}: frame on {names.image_raw(cam)} dropped: {exc}')
            return
        detections = {o: d if d is not None and d.confidence >= self.cfg.min_confidence else None
                      for o, d in detections.items()}
        frame_id = msg.header.frame_id or names.optical_frame(cam)
        for obj, d in detections.items():
            if d is not None:
                self._px_pubs[cam, obj].publish(convert.point_to_msg(d.uv, stamp, frame_id))
        if self.cfg.annotate:
            self._annotated_pubs[cam].publish(
                convert.image_to_msg(annotate(rgb, detections), stamp, frame_id))
        calibrated = state.calibrated()
        if calibrated is None:
            return
        if state.size != (rgb.shape[1], rgb.shape[0]):
            self._warnings.warn(f'size:{cam}', f'camera {cam}: image {rgb.shape[1]}x{rgb.shape[0]} but '
                       f'camera_info {state.size[0]}x{state.size[1]}: not triangulated')
            return
        for group in self.matcher.add(cam, stamp, FrameDetections(calibrated, detections),
                                      self._stereo_cameras(now)):
            self._paired = now
            self._publish_world(group.stamp_ns, list(group.items.values()))

    def _on_info(self, cam: str) -> None:
        info, state = self._infos.info[cam], self.cams[cam]
        state.k, state.distortion, state.size = info.k, info.distortion, info.size

    def _on_pose(self, cam: str, msg: PoseStamped) -> None:
        try:
            position, rotation = convert.pose_from_msg(msg)
        except MessageError as exc:
            self._warnings.warn(f'pose:{cam}', f'camera {cam}: {names.camera_pose(cam)} ignored: '
                                               f'{exc}')
            return
        if msg.header.frame_id not in ('', names.WORLD_FRAME):
            self._warnings.warn(f'pose:{cam}', f'camera {cam}: pose in frame {msg.header.frame_id!r}, '
                       f'expected {names.WORLD_FRAME!r}: ignored (no tf here)')
            return
        state = self.cams[cam]
        state.position, state.rotation = position, rotation
        self.get_logger().info(f'camera {cam}: pose received')

    # --- world points ----------------------------------------------------------------------

    def _stereo_cameras(self, now: float) -> list[str]:
        """Calibrated cameras that are delivering frames: a group waits for all of them."""
        return [c for c, s in self.cams.items() if s.calibrated() is not None
                and s.last_frame is not None and now - s.last_frame <= self.cfg.camera_timeout_s]

    def _publish_world(self, stamp_ns: int, frames: list[FrameDetections]) -> None:
        for obj in names.OBJECTS:
            seen = [(f.camera, f.detections[obj].uv) for f in frames if f.detections[obj] is not None]
            if len(seen) < 2:
                continue
            tri = triangulate([s[0] for s in seen], [s[1] for s in seen])
            if tri is None:
                continue
            if tri.rms_px > self.cfg.max_reprojection_px:
                self._warnings.warn(f'reproj:{obj}', f'{obj}: reprojection error {tri.rms_px:.1f} px > '
                           f'{self.cfg.max_reprojection_px} px (mismatched blobs or a bad '
                           'calibration): no world point')
                continue
            self._visual_pubs[obj].publish(convert.point_to_msg(tri.point, stamp_ns, names.WORLD_FRAME))
            if obj not in self._triangulated:
                self._triangulated.add(obj)
                self.get_logger().info(f'{obj}: first world point ({len(seen)} cameras)')

    # --- health ----------------------------------------------------------------------------

    def _check_cameras(self) -> None:
        now = time.monotonic()
        timeout = self.cfg.camera_timeout_s
        if now - self._started < timeout:
            return
        for cam, s in self.cams.items():
            if s.last_frame is None:
                self._warnings.warn(f'silent:{cam}', f'camera {cam}: no frame on {names.image_raw(cam)} yet')
            elif now - s.last_frame > timeout and not s.silent:
                s.silent = True
                self.get_logger().warning(f'camera {cam}: stopped publishing (no frame for '
                                          f'{now - s.last_frame:.1f} s)')
            if s.last_frame is not None and s.k is None:
                self._warnings.warn(f'noinfo:{cam}', f'camera {cam}: no valid {names.camera_info(cam)}: '
                           'pixel points only, no world points')
            elif len(self.cams) > 1 and s.last_frame is not None and s.position is None:
                self._warnings.warn(f'nopose:{cam}', f'camera {cam}: no {names.camera_pose(cam)}: '
                           'pixel points only, no world points')
        self._check_pairing(now)

    def _check_pairing(self, now: float) -> None:
        """Warn when calibrated cameras deliver frames but never of one stamp: they are not
        triggered together, and without a pair there is no world point."""
        stereo, dropped = self._stereo_cameras(now), self.matcher.dropped
        unpaired = now - self._paired
        if len(stereo) >= 2 and dropped > self._dropped_seen and unpaired > self.cfg.camera_timeout_s:
            self._warnings.warn('unpaired', f'cameras {stereo}: no frames of one stamp for {unpaired:.1f} s '
                                f'({dropped} incomplete groups dropped): no world points; stereo '
                                'needs the cameras exposed together and their frames stamped alike')
        self._dropped_seen = dropped


def main(args: list[str] | None = None) -> int:
    return run(TargetDetectorNode, args, name=NODE_NAME)


if __name__ == '__main__':
    sys.exit(main())
