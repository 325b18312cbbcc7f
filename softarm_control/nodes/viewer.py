"""`viewer`: the graph as a live Foxglove view on a local WebSocket (thin: messages in,
`FoxgloveView` calls; the channels are listed in softarm_control.view.foxglove_view).

    viewer --ros-args --params-file config/<arm>.yaml [-p port:=8765] [-p use_sim_time:=true]
    # then in Foxglove: Open connection -> Foxglove WebSocket -> ws://127.0.0.1:8765

Subscribes `robot_description` (latched URDF: the arm is drawn from it, its transforms
computed here since tf2 is not needed), `joint_states`, every camera it finds in the graph
(`camera/<cam>/image_raw`, `camera/<cam>/<object>_px`, `camera/<cam>/lattice_px`), and
`sim/target` + `sim/hand` (ground truth), else `visual/target` + `visual/hand` (triangulated:
the real arm), for the reach error.
Publishes nothing on ROS.
"""

from __future__ import annotations

import re
import sys

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray, String

from softarm_control.params.viewer import NODE_NAME, ViewerConfig
from softarm_control.ros.runtime import declare_config, qos_profile, run
from softarm_control.ros.throttled import ThrottledWarnings
from softarm_control.view.foxglove_view import FoxgloveView, ViewRates
from softarm_core.urdf import UrdfError, parse_urdf
from softarm_msgs import convert, names, qos
from softarm_msgs.errors import MessageError


def _stamp(stamp_ns: int) -> int:
    """A message stamp the view can show (Foxglove's timestamps are unsigned)."""
    if stamp_ns < 0:
        raise MessageError(f'header.stamp: {stamp_ns} ns is before 1970')
    return stamp_ns


_IMAGE_TOPIC = re.compile(r'^/?(?:.*/)?camera/([A-Za-z0-9_]+)/image_raw$')


class ViewerNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.cfg = declare_config(self, ViewerConfig)
        cfg = self.cfg
        self.view = FoxgloveView(cfg.host, cfg.port, ViewRates(
            image_hz=cfg.image_rate_hz, transforms_hz=cfg.transforms_rate_hz,
            reach_hz=cfg.reach_rate_hz), cfg.jpeg_quality, names.WORLD_FRAME)
        self._cameras: set[str] = set()
        self._warnings = ThrottledWarnings(self.get_logger())
        state = qos_profile(qos.STATE)
        self.create_subscription(String, names.ROBOT_DESCRIPTION, self._on_description,
                                 qos_profile(qos.LATCHED))
        self.create_subscription(JointState, names.JOINT_STATES, self._on_joint_states, state)
        self._sources = ('sim', 'visual') if cfg.reach_source == 'auto' else (cfg.reach_source,)
        self._targets: dict[str, np.ndarray] = {}
        self._sim_heard = False
        for source in self._sources:
            point = names.sim_point if source == 'sim' else names.visual_point
            self.create_subscription(PointStamped, point('target'),
                                     lambda m, s=source: self._on_target(s, m), state)
            self.create_subscription(PointStamped, point('hand'),
                                     lambda m, s=source: self._on_hand(s, m), state)
        self.create_timer(cfg.discovery_period_s, self._discover_cameras)
        self._discover_cameras()
        self.get_logger().info(
            f'Foxglove view on {self.view.url} (Foxglove: Open connection -> Foxglove '
            f'WebSocket -> {self.view.url}); reach error from {" or ".join(self._sources)}')

    def _warn(self, what: str, exc: Exception) -> None:
        self._warnings.ignoring(what, exc)         # throttled per topic

    def _discover_cameras(self) -> None:
        for topic, _types in self.get_topic_names_and_types():
            m = _IMAGE_TOPIC.match(topic)
            if m and m.group(1) not in self._cameras:
                self._add_camera(m.group(1))

    def _add_camera(self, cam: str) -> None:
        self._cameras.add(cam)
        self.create_subscription(Image, names.image_raw(cam), lambda m: self._on_image(cam, m),
                                 qos_profile(qos.IMAGE))
        for obj in names.OBJECTS:
            self.create_subscription(PointStamped, names.pixel_point(cam, obj),
                                     lambda m, o=obj: self._on_pixel(cam, o, m),
                                     qos_profile(qos.STATE))
        self.create_subscription(Float64MultiArray, names.lattice_px(cam),
                                 lambda m: self._on_lattice(cam, m), qos_profile(qos.LATCHED))
        self.get_logger().info(f'showing camera {cam}')

    def _on_description(self, msg: String) -> None:
        try:
            model = parse_urdf(msg.data)
        except UrdfError as exc:
            self._warn(names.ROBOT_DESCRIPTION, exc)
            return
        self.view.set_robot(model)
        self.get_logger().info(f'robot {model.name!r}: {len(model.links)} links, '
                               f'joints {list(model.joint_names)}')

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            position, velocity = convert.joint_state_from_msg(msg, list(msg.name))
            stamp = _stamp(convert.stamp_to_ns(msg.header.stamp))
        except MessageError as exc:
            self._warn(names.JOINT_STATES, exc)
            return
        self.view.show_joints(list(msg.name), position, velocity, stamp)

    def _on_image(self, cam: str, msg: Image) -> None:
        try:
            rgb = convert.image_from_msg(msg)
            stamp = _stamp(convert.stamp_to_ns(msg.header.stamp))
        except MessageError as exc:
            self._warn(names.image_raw(cam), exc)
            return
        self.view.show_image(cam, rgb, stamp, msg.header.frame_id or names.optical_frame(cam))

    def _on_pixel(self, cam: str, obj: str, msg: PointStamped) -> None:
        try:
            uv, stamp = convert.pixel_from_msg(msg)
            _stamp(stamp)
        except MessageError as exc:
            self._warn(names.pixel_point(cam, obj), exc)
            return
        self.view.show_detection(cam, obj, uv, stamp)

    def _on_lattice(self, cam: str, msg: Float64MultiArray) -> None:
        try:
            grid = convert.lattice_from_msg(msg)
        except MessageError as exc:
            self._warn(names.lattice_px(cam), exc)
            return
        self.view.show_lattice(cam, grid, self.get_clock().now().nanoseconds)

    def _point(self, source: str, obj: str, msg: PointStamped) -> tuple[np.ndarray, int] | None:
        self._sim_heard |= source == 'sim'
        try:
            xyz, stamp = convert.point_from_msg(msg)
            return xyz, _stamp(stamp)
        except MessageError as exc:
            self._warn((names.sim_point if source == 'sim' else names.visual_point)(obj), exc)
            return None

    def _on_target(self, source: str, msg: PointStamped) -> None:
        point = self._point(source, 'target', msg)
        if point is not None:
            self._targets[source] = point[0]

    def _on_hand(self, source: str, msg: PointStamped) -> None:
        point = self._point(source, 'hand', msg)
        if point is None or (source == 'visual' and self._sim_heard):
            return                  # ground truth wins where there is one
        target = self._targets.get(source)
        if target is not None:
            try:
                self.view.show_points(target, point[0], point[1])
            except ValueError as exc:           # a point too far off to measure
                self._warn((names.sim_point if source == 'sim' else names.visual_point)('hand'),
                           exc)

    def close(self) -> None:
        self.view.close()


def main(args: list[str] | None = None) -> int:
    return run(ViewerNode, args, name=NODE_NAME)


if __name__ == '__main__':
    sys.exit(main())
