"""The latest valid `camera/<cam>/camera_info` of each camera a node listens to.

Nodes normalize pixels by each camera's image size and triangulate with its K; they all
take both from camera_info, through this one piece. A bad message is ignored with a
throttled warning and the previous calibration stays.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo

from softarm_control.ros.runtime import qos_profile
from softarm_control.ros.throttled import ThrottledWarnings
from softarm_msgs import convert, names, qos
from softarm_msgs.errors import MessageError


@dataclass(frozen=True)
class Intrinsics:
    """One camera's calibration as camera_info gives it."""

    k: np.ndarray                  # (3, 3) camera matrix, px
    distortion: np.ndarray         # (N,) plumb_bob coefficients (may be empty)
    size: tuple[int, int]          # (width, height), px


class CameraInfoCache:
    """Subscribes camera_info of `cameras` on `node`; `info[cam]` is the newest valid one.

    on_update(cam) runs (in the subscription callback) after each valid message.
    """

    def __init__(self, node: Node, cameras: Sequence[str], warnings: ThrottledWarnings,
                 on_update: Callable[[str], None] | None = None) -> None:
        self.cameras = list(cameras)
        self.info: dict[str, Intrinsics] = {}
        self._warnings = warnings
        self._on_update = on_update
        self._node = node
        self._subs: list = []
        self.listen(True)

    def listen(self, on: bool) -> None:
        """Subscribe (on) or unsubscribe camera_info; what has arrived stays in `info`. A
        node that needs no pixels for a while (the corrector while babbling) stops taking a
        message with every frame."""
        if on and not self._subs:
            self._subs = [self._node.create_subscription(
                CameraInfo, names.camera_info(cam), lambda m, c=cam: self.on_message(c, m),
                qos_profile(qos.IMAGE)) for cam in self.cameras]
        elif not on:
            for sub in self._subs:
                self._node.destroy_subscription(sub)
            self._subs = []

    def on_message(self, cam: str, msg: CameraInfo) -> None:
        try:
            k, d, width, height = convert.camera_info_from_msg(msg)
        except MessageError as exc:
            self._warnings.ignoring(names.camera_info(cam), exc)
            return
        self.info[cam] = Intrinsics(k, d, (width, height))
        if self._on_update is not None:
            self._on_update(cam)

    def ready(self) -> bool:
        """Every camera has a valid camera_info."""
        return all(cam in self.info for cam in self.cameras)

    def sizes(self) -> list[tuple[int, int]]:
        """(width, height) of every camera, in `cameras` order (KeyError while not ready)."""
        return [self.info[cam].size for cam in self.cameras]
