"""`camera`: an OpenCV capture device, a video file or an emulated camera as a ROS camera.

    camera --ros-args -r __node:=camera_left --params-file config/hardware.yaml

Publishes `camera/<camera>/image_raw` (rgb8) and, with a calibration file (ROS
camera_calibration YAML, `softarm_control.vision.calibration`), `camera/<camera>/camera_info` with
the same stamp; with an extrinsics file, the latched `camera/<camera>/pose`. Frames are read
in a thread of their own (a device read blocks), stamped with the node clock at capture;
with `sync: grid` every camera of the rig reads at the points of one wall-clock grid of
`rate_hz` and stamps the frame with its grid time, so the frames of the rig's cameras carry
equal stamps and the detector pairs them (stereo pairs only equal stamps).
A frame whose size differs from the calibration is published without camera_info (a
calibration for another size would be wrong), with a throttled warning.

`source: emulated` is the camera of the emulated drive (`softarm emulate-drive --scene
FILE`): camera `camera` of the arm's MuJoCo model renders the arm's state from `scene_file`
at `rate_hz` wall-clock frames per second (`softarm_sim.emulated_camera`), triggered on a shared
wall-clock grid so the cameras' frames carry equal stamps. Rendering runs
here rather than in the emulator so the drive's 100 Hz loop never waits for a GL frame and
each camera is its own process, as real cameras are; the node publishes exactly what it
publishes for a device (same stamps, calibration files, warnings), so the graph downstream
cannot tell an emulated camera from a real one.
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, Image

from softarm_control.params.camera import EMULATED, NODE_NAME, CameraConfig
from softarm_control.ros.runtime import declare_config, health, qos_profile, run
from softarm_control.ros.throttled import ThrottledWarnings
from softarm_control.vision.calibration import (
    CalibrationError,
    CameraCalibration,
    Extrinsics,
    load_calibration,
    load_extrinsics,
)
from softarm_control.vision.frame_sync import next_trigger_ns
from softarm_core.config import ConfigError
from softarm_core.paths import config_dir
from softarm_msgs import convert, names, qos
from softarm_msgs.names import WORLD_FRAME


def resolve(path: str) -> Path:
    """A config-relative path (as the other parameter files' file keys)."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else config_dir() / p


class _GridTrigger:
    """A camera's trigger on the rig's shared wall-clock grid of 1 / rate_hz: `wait` sleeps
    until the next exposure (`next_trigger_ns`), whose time `stamp_ns` stamps the frame."""

    def __init__(self, rate_hz: float, stop: threading.Event) -> None:
        self.period_ns = int(round(1e9 / rate_hz))
        self.stamp_ns = 0
        self._stop = stop

    def wait(self) -> bool:
        """Until the next exposure; False if stopped meanwhile."""
        self.stamp_ns = next_trigger_ns(time.time_ns(), self.stamp_ns, self.period_ns)
        return not self._stop.wait(max(0.0, (self.stamp_ns - time.time_ns()) * 1e-9))


class _Emulated:
    """The subset of cv2.VideoCapture the capture loop uses, over an EmulatedCamera (RGB).

    A hardware-triggered stereo rig: every emulated camera exposes on the same wall-clock
    grid (multiples of 1 / rate_hz of the system clock, the nodes' clock on hardware) and is
    stamped with its grid time, so the frames of one trigger carry equal stamps and the
    detector triangulates them as it does the simulator's. A camera whose render overruns
    the period takes every 2**k-th trigger (`next_trigger_ns`), so slow cameras still
    expose together."""

    def __init__(self, cfg: CameraConfig, stop: threading.Event) -> None:
        from softarm_sim.emulated_camera import EmulatedCamera
        try:
            self.camera = EmulatedCamera(cfg.arm, cfg.camera, Path(cfg.scene_file).expanduser(),
                                         cfg.width, cfg.height)
        except ValueError as exc:
            raise ConfigError(f'source emulated: {exc}') from None
        self.error = ''
        self.trigger = _GridTrigger(cfg.rate_hz, stop)

    @property
    def stamp_ns(self) -> int:
        return self.trigger.stamp_ns

    def read(self) -> tuple[bool, np.ndarray | None]:
        from softarm_sim.emulated_camera import SceneFileError
        self.trigger.wait()   # stopped meanwhile: the capture loop ends after this frame
        try:
            rgb, _ = self.camera.read()
        except SceneFileError as exc:   # the emulator not (yet, or no longer) running
            self.error = str(exc)
            return False, None
        return True, rgb

    def get(self, prop: int) -> float:
        return 0.0

    def release(self) -> None:
        self.camera.close()


def open_source(cfg: CameraConfig, stop: threading.Event) -> cv2.VideoCapture | _Emulated:
    """The opened capture, or FileNotFoundError naming the source."""
    if cfg.source == EMULATED:
        return _Emulated(cfg, stop)
    src: int | str = int(cfg.source) if cfg.source.isdigit() else cfg.source
    if isinstance(src, str) and '://' not in src and not Path(src).expanduser().is_file():
        raise FileNotFoundError(f'source: no such video file {src!r}')
    cap = cv2.VideoCapture(src if isinstance(src, int) else str(Path(src).expanduser()))
    if not cap.isOpened():
        raise FileNotFoundError(f'source: cannot open {cfg.source!r} as a capture device or video')
    if isinstance(src, int):
        if cfg.sync == 'grid':   # read at the trigger: the device's next frame, not a queued one
            cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
        if cfg.width:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, cfg.width)
        if cfg.height:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, cfg.height)
    return cap


class CameraNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.cfg = declare_config(self, CameraConfig)
        cfg = self.cfg
        try:
            self.calibration: CameraCalibration | None = \
                load_calibration(resolve(cfg.calibration_file)) if cfg.calibration_file else None
            extrinsics: Extrinsics | None = \
                load_extrinsics(resolve(cfg.extrinsics_file)) if cfg.extrinsics_file else None
        except CalibrationError as exc:
            raise ConfigError(str(exc)) from None
        if extrinsics is not None and extrinsics.camera_name not in ('', cfg.camera):
            raise ConfigError(f'{cfg.extrinsics_file}: camera_name {extrinsics.camera_name!r} '
                              f'is not this camera ({cfg.camera!r})')
        self.frame_id = cfg.frame_id or names.optical_frame(cfg.camera)
        self._stop = threading.Event()
        self.cap = open_source(cfg, self._stop)
        self.emulated = cfg.source == EMULATED
        self.is_file = not cfg.source.isdigit() and not self.emulated
        fps = self.cap.get(cv2.CAP_PROP_FPS)
        # A file plays at its own rate unless told otherwise; a device paces itself.
        self.period = 1.0 / cfg.rate_hz if cfg.rate_hz > 0 else \
            (1.0 / fps if self.is_file and fps and fps > 0 else 0.0)
        image_qos = qos_profile(qos.IMAGE)
        self.image_pub = health(self).publisher(Image, names.image_raw(cfg.camera), image_qos)
        self.info_pub = health(self).publisher(CameraInfo, names.camera_info(cfg.camera), image_qos)
        if extrinsics is not None:
            self.pose_pub = health(self).publisher(PoseStamped, names.camera_pose(cfg.camera),
                                                  qos_profile(qos.LATCHED))
            self.pose_pub.publish(convert.pose_to_msg(extrinsics.position, extrinsics.rotation,
                                                      self.get_clock().now().nanoseconds, WORLD_FRAME))
        if self.calibration is None:
            self.get_logger().warning('no calibration_file: camera_info is not published '
                                      '(the detector gives pixels only, no world points)')
        self._warnings = ThrottledWarnings(self.get_logger())
        self.frames = 0
        self._thread = threading.Thread(target=self._capture_loop, daemon=True)
        self._thread.start()
        self.get_logger().info(f'camera {cfg.camera}: {cfg.source!r} -> {names.image_raw(cfg.camera)}'
                               f'{f" at {1 / self.period:.1f} Hz" if self.period else ""}')

    def _capture_loop(self) -> None:
        try:
            self._capture_frames()
        finally:
            if self.emulated:   # its GL context belongs to this thread
                self.cap.release()

    def _capture_frames(self) -> None:
        next_t = time.monotonic()
        # A software trigger: read at the rig's next grid point, stamped with it (an
        # emulated camera has its own).
        trigger = _GridTrigger(self.cfg.rate_hz, self._stop) \
            if self.cfg.sync == 'grid' and not self.emulated else None
        while not self._stop.is_set():
            if trigger is not None and not trigger.wait():
                return
            ok, frame = self.cap.read()
            if not ok:
                if self.is_file and self.cfg.loop and self.frames > 0:
                    self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
                    continue
                if self.is_file:
                    self.get_logger().info(f'end of {self.cfg.source!r} after {self.frames} frames')
                    return
                why = self.cap.error if self.emulated else f'device {self.cfg.source}'
                self._warnings.warn('read', f'camera {self.cfg.camera}: no frame from {why}')
                time.sleep(0.1)
                continue
            if not self.context.ok():
                return   # shutting down: rclpy's context is gone under this thread
            try:
                if self.emulated:
                    self._publish(frame, self.cap.stamp_ns)   # paced by its trigger
                    continue
                self._publish(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB),
                              None if trigger is None else trigger.stamp_ns)
            except Exception:  # noqa: BLE001 - a publish racing the shutdown
                if self._stop.is_set() or not self.context.ok():
                    return
                raise
            if self.period and trigger is None:
                next_t += self.period
                delay = next_t - time.monotonic()
                if delay > 0:
                    self._stop.wait(delay)
                else:
                    next_t = time.monotonic()   # late: do not burst to catch up

    def _publish(self, rgb: np.ndarray, stamp: int | None = None) -> None:
        """Frame and camera_info, stamped `stamp` (ns; None: the node clock now)."""
        stamp = self.get_clock().now().nanoseconds if stamp is None else stamp
        self.image_pub.publish(convert.image_to_msg(rgb, stamp, self.frame_id))
        self.frames += 1
        cal = self.calibration
        if cal is None:
            return
        h, w = rgb.shape[:2]
        if (w, h) != (cal.width, cal.height):
            self._warnings.warn('size', f'camera {self.cfg.camera}: frame {w}x{h} but calibration '
                       f'{cal.width}x{cal.height}: camera_info not published')
            return
        info = convert.camera_info_to_msg(cal.k, cal.width, cal.height, stamp, self.frame_id,
                                          cal.distortion, cal.distortion_model,
                                          cal.rectification, cal.projection)
        self.info_pub.publish(info)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        if not self.emulated:
            self.cap.release()


def main(args: list[str] | None = None) -> int:
    return run(CameraNode, args, name=NODE_NAME)


if __name__ == '__main__':
    sys.exit(main())
