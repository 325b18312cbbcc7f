"""`cerebellar_corrector`: the cerebellar stage as a node (thin: messages in, loop calls, out).

    cerebellar_corrector --ros-args --params-file config/<arm>.yaml [-p use_sim_time:=true]

Inputs
- `motor_command`: V_s from the sofm_controller, normalized motor units in [0, 1] per joint
  (plain `data` with an empty layout is accepted too).
- `camera/<cam>/{target,hand,wrist}_px` for every configured camera (the map's space:
  pixels normalized by each camera's `camera_info` size), `camera/<cam>/camera_info` and the
  latched `camera/<cam>/pose` (calibration). delta and the task key are measured in the
  images (pixels, RMS over cameras, against `workspace_extent_px`), or with two or more
  cameras and `workspace_extent_m` > 0 between the triangulated points (world, m), as the
  in-process experiment does for stereo; gamma as in `softarm_control.learning.wrist_geometry`.
- `joint_states`: encoders (the wrist axis through the kinematic model) and speeds (rest).
- `sofm_controller/babbling` (std_msgs/Bool, latched, optional): while true, pass-through,
  with joint_states, the pixels and camera_info unsubscribed (nothing else to do).
- `sofm_controller/answer` (sensor_msgs/JointState, optional): each V_s stamped with the target
  frame it answers. Once one has come, tasks begin only from these, paired by stamp with that
  frame's target view: a V_s still in flight from before the target moved (under load the map
  lags a few frames) never starts the new target's task. Without them (a map node of one's
  own), a V_s is paired with the newest view.

Output: V_s + v_c (eq. 10) on `joint_command` (`planar`, `limb3d`) or as `pressure_command`
(`softarm`: `softarm_msgs.convert.motor_to_pressures` with `stiffness_kpa`, `max_kpa`).
Before the command of each rest of the practice (`skip_settle_frames`), `camera/skip_settle`
(std_msgs/Empty): the simulator in lock-step renders no frame while the arm settles, as none
of them is used (a view at rest takes frames stamped from the rest on), and its physics runs
through the settle; a real camera node ignores it.
Disabled (service `cerebellar_corrector/enable`, std_srvs/SetBool), babbling, or without a
workspace extent, every V_s is passed through unchanged. Switched on, it begins at once the
task of the target the map answered last, from that answer (`PracticeLoop.restart`); a
target that moves begins a new task on the next V_s.

Practice is `softarm_control.learning.practice.PracticeLoop`, the class every in-process
experiment runs. Its reports go to `cerebellar_corrector/practice` (diagnostic_msgs/
DiagnosticStatus, qos.EVENTS: reliable; `softarm_msgs.practice.PracticeEvent` as KeyValue
pairs, `softarm_msgs.convert.practice_to_msg`): task started, every iteration with its
observed delta, the outcome (reached, iterations, final delta, replayed); and to the log.
With `memory_file` (a map file), the task memory is loaded at start and written back into
that file after every stored task.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped, PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Empty, Float64MultiArray
from std_srvs.srv import SetBool

from softarm_control.learning.cerebellum import Cerebellum
from softarm_control.learning.movement import ServoPostureCommand
from softarm_control.learning.pairing import remember
from softarm_control.learning.practice import PracticeLoop
from softarm_control.learning.task_memory import MemoryFileError, attach_to_map_file, load_memory
from softarm_control.learning.wrist_geometry import WristAxisModel, WristGeometry
from softarm_control.params.cerebellar_corrector import NODE_NAME, CerebellarCorrectorConfig
from softarm_control.ros.camera_info import CameraInfoCache
from softarm_control.ros.runtime import declare_config, health, qos_profile, run
from softarm_control.ros.throttled import Throttle, ThrottledWarnings
from softarm_control.vision.observation import normalize_pixels
from softarm_control.vision.stereo import CalibratedCamera
from softarm_core.arms import pressure_driven
from softarm_core.config import ConfigError
from softarm_msgs import convert, names, qos
from softarm_msgs.errors import MessageError
from softarm_msgs.practice import PracticeEvent


class CerebellarCorrectorNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.cfg = declare_config(self, CerebellarCorrectorConfig)
        cfg = self.cfg
        self._enabled = cfg.enabled
        self._babbling = False
        self._poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._pixels: dict[str, dict[str, tuple[np.ndarray, int]]] = {
            obj: {} for obj in names.OBJECTS}
        self._joint_names: list[str] | None = None
        self._v_s: np.ndarray | None = None
        # The map's newest answer with the target view it answered, (r, V_s): switched on,
        # the corrector begins that task at once (the arm at V_s may hide the target from a
        # camera, and then no frame would bring another V_s).
        self._view: np.ndarray | None = None
        self._answer: tuple[np.ndarray, np.ndarray] | None = None
        # Stamped answers (sofm_controller/answer): target views and answers by image stamp,
        # the newest few, until each answer meets its view (either may come first).
        self._paired = False            # an answer has come: tasks begin from answers only
        self._views: dict[int, np.ndarray] = {}
        self._answers: dict[int, np.ndarray] = {}
        self._answer_ns = -1            # stamp of the frame self._answer answers
        self._loop: PracticeLoop | None = None
        self._axis: WristAxisModel | None = None
        self._cb = self._initial_cerebellum()

        self._warnings = ThrottledWarnings(self.get_logger())
        self._log_throttle = Throttle(10.0)
        self._cameras = CameraInfoCache(self, cfg.cameras, self._warnings)
        command_qos = qos_profile(qos.COMMAND)
        self._pressure = pressure_driven(cfg.arm)
        topic = names.command_topic(cfg.arm)
        self._pub = health(self).publisher(Float64MultiArray, topic, command_qos)
        self._practice_pub = health(self).publisher(DiagnosticStatus, names.CEREBELLAR_PRACTICE,
                                                   qos_profile(qos.EVENTS))
        self._skip_pub = health(self).publisher(Empty, names.CAMERA_SKIP_SETTLE, command_qos)
        self.create_subscription(Float64MultiArray, names.MOTOR_COMMAND, self._on_motor,
                                 command_qos)
        self.create_subscription(JointState, names.SOFM_ANSWER, self._on_answer, command_qos)
        self.create_subscription(Bool, names.SOFM_BABBLING, self._on_babbling,
                                 qos_profile(qos.LATCHED))
        for cam in cfg.cameras:
            self.create_subscription(PoseStamped, names.camera_pose(cam),
                                     lambda m, c=cam: self._on_pose(c, m),
                                     qos_profile(qos.LATCHED))
        # What the corrector senses (joint_states, every camera's pixels; camera_info in
        # `_cameras`) is subscribed only while the map is not babbling: babbling, it passes
        # V_s through and these messages, a few per step, were most of its work.
        self._senses: list = []
        self._sense(True)
        self.create_service(SetBool, names.CEREBELLAR_ENABLE, self._on_enable)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # On the node's clock (sim time): points q of a movement. A sim-time timer fires at
        # every control period of simulated time, so at 10x real time 1000 times a wall second:
        # it runs only while a task is practised, the only time a tick acts.
        self._tick_timer = self.create_timer(1.0 / cfg.control_rate_hz, self._on_tick)
        self._last_msg: Float64MultiArray | None = None
        # On the wall clock: a drive's watchdog counts wall time, whatever the sim's pace
        # (`_on_hold` says when it fires).
        self._hold_timer = self.create_timer(
            1.0 / cfg.hold_rate_hz, self._on_hold,
            clock=Clock(clock_type=ClockType.STEADY_TIME)) if cfg.hold_rate_hz > 0 else None
        self._update_tick_timer()
        self.get_logger().info(
            f'{cfg.arm}: {"enabled" if self._enabled else "disabled"}, variant '
            f'{cfg.cerebellum.variant}, delta-hat {cfg.cerebellum.delta_hat:.2%}, output {topic}')

    # --- setup ---------------------------------------------------------------------------

    def _initial_cerebellum(self) -> Cerebellum | None:
        """From memory_file (if it holds a memory), else built once the sizes are known."""
        cfg = self.cfg
        if not cfg.memory_file or not Path(cfg.memory_file).is_file():
            return None
        try:
            cb = load_memory(cfg.memory_file, cfg.arm, cfg.cerebellum)
        except MemoryFileError as exc:
            raise ConfigError(f'memory_file: {exc}') from None
        if cb is not None:
            self.get_logger().info(f'loaded {len(cb.memory)} stored task(s) from {cfg.memory_file}')
        return cb

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _ensure_loop(self) -> PracticeLoop | None:
        if self._loop is not None:
            return self._loop
        cfg = self.cfg
        if self._v_s is None or not self._cameras.ready():
            return None
        scale = np.array([s for size in self._cameras.sizes() for s in size], dtype=np.float64)
        world, extent = self._extent()
        if self._cb is None and extent <= 0:
            # before the geometry: it loads the arm's model, on every V_s while this lasts
            # throttled here: rclpy's own throttle looks up its caller's source on every call
            if self._log_throttle.due('no extent'):
                self.get_logger().error('no workspace extent (workspace_extent_px = 0 and no '
                                        'task memory in memory_file): passing V_s through')
            return None
        geometry = self._geometry()
        if world and geometry is None:
            return None     # delta is measured between triangulated points: wait for them
        metric = geometry.world_point if world else None
        if self._cb is None:
            self._cb = Cerebellum(cfg.cerebellum, self._v_s.size, extent,
                                  n_views=len(cfg.cameras), scale=scale, metric=metric)
        else:
            self._cb.scale, self._cb.metric = scale, metric
        hold = None
        if self._joint_names is not None and not self._pressure:
            from softarm_sim.arms import model_path
            hold = ServoPostureCommand.for_model(model_path(cfg.arm), self._joint_names)
        # built as the in-process experiment builds it (experiment.cerebellar.run_variant)
        self._loop = PracticeLoop(self._cb, geometry, cfg.movement, cfg.max_iterations,
                                  self._on_practice, hold=hold)
        return self._loop

    def _extent(self) -> tuple[bool, float]:
        """(world, extent): delta between triangulated points against workspace_extent_m
        (two or more cameras and that extent set), else in the images against
        workspace_extent_px."""
        cfg = self.cfg
        world = len(cfg.cameras) >= 2 and cfg.workspace_extent_m > 0
        return world, cfg.workspace_extent_m if world else cfg.workspace_extent_px

    def _on_practice(self, event: PracticeEvent) -> None:
        line = event.describe()
        if event.kind == 'started' and self._loop is not None:
            # what the task begins from: a start far off its target is told apart here
            # (an answer to another target, or a view of another one)
            loop = self._loop
            line += (f'; V_s {np.array2string(loop.v_s, precision=4)}, target r '
                     f'{np.array2string(loop.target, precision=4)}')
        self.get_logger().info(line)
        try:
            self._practice_pub.publish(convert.practice_to_msg(event))
        except MessageError as exc:
            self.get_logger().error(f'not publishing the practice report: {exc}')

    def _geometry(self) -> WristGeometry | None:
        cfg = self.cfg
        if self._joint_names is None or not self._cameras.ready() \
                or any(c not in self._poses for c in cfg.cameras):
            if self._log_throttle.due('no calibration'):
                self.get_logger().warning('no calibration (camera_info + pose) or joint_states '
                                          'yet: gamma = 0 until they arrive')
            return None
        cams = [CalibratedCamera(k=self._cameras.info[c].k, position=self._poses[c][0],
                                 rotation=self._poses[c][1]) for c in cfg.cameras]
        return WristGeometry(cams, self._cameras.sizes(), self._wrist_axis())

    def _wrist_axis(self) -> WristAxisModel:
        """The wrist's kinematic model, loaded from the arm's MJCF once (the joints' names
        come once, with the first joint_states)."""
        if self._axis is None:
            from softarm_sim.arms import model_path
            try:
                self._axis = WristAxisModel(model_path(self.cfg.arm), self._joint_names,
                                            self.cfg.wrist_joint)
            except ValueError as exc:
                raise ConfigError(f'wrist_joint: {exc}') from None
        return self._axis

    def _sense(self, on: bool) -> None:
        """Subscribe (on) or unsubscribe joint_states, the pixels and camera_info. The
        joint names and the calibration stay; the pixels go (frames from before babbling
        are not of the arm or the target after it)."""
        self._cameras.listen(on)
        if on and not self._senses:
            state_qos = qos_profile(qos.STATE)
            self._senses = [self.create_subscription(JointState, names.JOINT_STATES,
                                                     self._on_joint_states, state_qos)]
            self._senses += [
                self.create_subscription(PointStamped, names.pixel_point(cam, obj),
                                         lambda m, c=cam, o=obj: self._on_pixel(o, c, m),
                                         state_qos)
                for cam in self.cfg.cameras for obj in names.OBJECTS]
        elif not on:
            for sub in self._senses:
                self.destroy_subscription(sub)
            self._senses = []
            self._pixels = {obj: {} for obj in names.OBJECTS}
            self._view = None
            self._views.clear()
            self._answers.clear()

    # --- callbacks -----------------------------------------------------------------------

    def _on_pose(self, cam: str, msg: PoseStamped) -> None:
        try:
            self._poses[cam] = convert.pose_from_msg(msg)
        except MessageError as exc:
            self._warnings.ignoring(names.camera_pose(cam), exc)
            return
        if self._loop is not None and self._loop.geometry is None:
            self._loop.geometry = self._geometry()

    def _on_pixel(self, obj: str, cam: str, msg: PointStamped) -> None:
        try:
            self._pixels[obj][cam] = convert.pixel_from_msg(msg)
        except MessageError as exc:
            self._warnings.ignoring(names.pixel_point(cam, obj), exc)
            return
        r = self._visual(obj)
        if obj == 'target' and r is not None:
            self._view = r
            stamp = self._pixels[obj][self.cfg.cameras[0]][1]
            remember(self._views, stamp, r, _PAIRING_FRAMES)
            self._pair(stamp)
        loop = self._loop
        if r is None or loop is None or not self._active():
            return
        if obj == 'target':
            loop.on_target(r, self._now_ns())     # a moved target begins a new task
            self._update_tick_timer()
        elif obj == 'hand':
            # The image stamp, not the time of receipt: the loop takes a view "at rest" only
            # from a frame of the arm at rest, never from an older frame still in flight.
            loop.on_hand(r, self._pixels[obj][self.cfg.cameras[0]][1])
        else:
            loop.on_wrist(r)

    def _visual(self, obj: str) -> np.ndarray | None:
        """r of `obj` once every camera has a frame of it with one stamp."""
        seen = self._pixels[obj]
        if not self._cameras.ready() or any(c not in seen for c in self.cfg.cameras):
            return None
        if len({seen[c][1] for c in self.cfg.cameras}) != 1:
            return None
        uv = np.array([seen[c][0] for c in self.cfg.cameras])
        return normalize_pixels(uv, self._cameras.sizes())

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            names_ = self._joint_names or list(msg.name)
            if not names_:     # the wrist model needs the joints by name
                raise MessageError('name: empty (no joint names)')
            position, velocity = convert.joint_state_from_msg(msg, names_)
        except MessageError as exc:
            self._warnings.ignoring(names.JOINT_STATES, exc)
            return
        first = self._joint_names is None
        self._joint_names = names_
        if self._loop is not None:
            if first and self._loop.geometry is None:
                self._loop.geometry = self._geometry()
            self._loop.on_joint_states(position, velocity, self._now_ns())

    def _on_motor(self, msg: Float64MultiArray) -> None:
        n = self._v_s.size if self._v_s is not None else len(msg.data)
        try:
            v_s = convert.motor_from_msg(msg, n)
        except MessageError as exc:
            self._warnings.ignoring(names.MOTOR_COMMAND, exc)
            return
        self._v_s = v_s
        if not self._babbling and self._view is not None and not self._paired:
            self._answer = (self._view, v_s)
        if not self._active():
            self._send(v_s)             # pass-through, unchanged
            return
        loop = self._ensure_loop()
        if loop is None:
            self._send(v_s)
            return
        if not self._paired and loop.target is None and self._view is not None:
            loop.on_target(self._view, self._now_ns())   # the view this V_s answers
        loop.on_motor_command(v_s, self._now_ns(), begin=not self._paired)
        if loop.session is None:
            self._send(v_s)             # no target seen: nothing to practise
        self._update_tick_timer()

    def _on_answer(self, msg: JointState) -> None:
        n = self._v_s.size if self._v_s is not None else len(msg.position)
        try:
            v_s, stamp = convert.answer_from_msg(msg, n)
        except MessageError as exc:
            self._warnings.ignoring(names.SOFM_ANSWER, exc)
            return
        self._paired = True
        if self._v_s is None:
            self._v_s = v_s             # the number of motors, for the loop
        remember(self._answers, stamp, v_s, _PAIRING_FRAMES)
        self._pair(stamp)

    def _pair(self, stamp: int) -> None:
        """The answer and the target view of frame `stamp`, once both are here: the newest
        such pair is what switching on begins from; practising, it may begin a task."""
        r, v_s = self._views.get(stamp), self._answers.get(stamp)
        if r is None or v_s is None or self._babbling:
            return
        del self._answers[stamp]
        if stamp > self._answer_ns:
            self._answer, self._answer_ns = (r, v_s), stamp
        loop = self._ensure_loop() if self._active() else None
        if loop is None:
            return
        if loop.target is None:
            loop.on_target(r, self._now_ns())           # the view this V_s answers
        loop.on_motor_command(v_s, self._now_ns(), answers=r)
        self._update_tick_timer()

    def _on_babbling(self, msg: Bool) -> None:
        self._babbling = bool(msg.data)
        if self._babbling:
            self._answer = None          # babbling commands answer no target
            if self._loop is not None:
                self._loop.reset()
        self._sense(not self._babbling)
        self._update_tick_timer()

    def _on_enable(self, request: SetBool.Request, response: SetBool.Response):
        was, self._enabled = self._enabled, bool(request.data)
        if not self._enabled:
            if self._loop is not None:
                self._loop.reset()
        elif not was and self._active() and self._answer is not None \
                and self._ensure_loop() is not None:
            self._loop.restart(*self._answer, self._now_ns())   # a task in flight goes on
        self._update_tick_timer()
        response.success = True
        response.message = 'enabled' if self._enabled else 'disabled: passing V_s through'
        self.get_logger().info(response.message)
        return response

    #: Parameters that may change while the node runs (`ros2 param set`, SetParameters): the
    #: extent the experiment measures while babbling reaches the corrector this way.
    LIVE_PARAMETERS = ('workspace_extent_px', 'workspace_extent_m')

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes: dict[str, float] = {}
        for p in params:
            if p.name not in self.LIVE_PARAMETERS:
                continue
            v = p.value
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                return SetParametersResult(successful=False,
                                           reason=f'{p.name}: {v!r} must be a number >= 0')
            changes[p.name] = float(v)
        if not changes:
            return SetParametersResult(successful=True)
        for key, v in changes.items():
            setattr(self.cfg, key, v)
        world, extent = self._extent()
        if self._cb is not None and extent > 0:
            self._cb.extent = extent      # a loaded memory keeps its tasks, on the new scale
        # Rebuilt on the next V_s with the new reference (a session in flight starts over).
        self._loop = None
        self._update_tick_timer()
        self.get_logger().info(
            'workspace extent ' + ', '.join(f'{k} = {v:g}' for k, v in changes.items())
            + f': delta-hat reference now {extent:g} {"m" if world else "px"}')
        return SetParametersResult(successful=True)

    def _active(self) -> bool:
        return self._enabled and not self._babbling

    def _practising(self) -> bool:
        """A task is practised: the only time a tick acts (else `_on_tick` does nothing; a
        finished task holds its command until the next begins)."""
        loop = self._loop
        return self._active() and loop is not None and loop.session is not None \
            and loop.phase != 'done'

    def _update_tick_timer(self) -> None:
        """Ticks only while practising; called wherever a task may begin or end."""
        if self._practising():
            if self._tick_timer.is_canceled():
                self._tick_timer.reset()
        elif not self._tick_timer.is_canceled():
            self._tick_timer.cancel()

    def _on_tick(self) -> None:
        loop = self._loop
        if loop is None or not self._active() or loop.session is None:
            self._update_tick_timer()
            return
        before = len(loop.outcomes)
        command = loop.tick(self._now_ns())
        if loop.take_rest_request() and self.cfg.skip_settle_frames:
            self._skip_pub.publish(Empty())     # before the command the rest waits after
        finished = len(loop.outcomes) != before
        if command is not None and (loop.phase != 'done' or finished):
            self._send(command)     # while practising every tick; once when a task ends
        if finished and loop.outcomes[-1].reached:
            self._persist()
        self._update_tick_timer()

    def _persist(self) -> None:
        path = self.cfg.memory_file
        if not path or self._cb is None:
            return
        if not Path(path).is_file():
            self.get_logger().warning(f'memory_file {path} is not a map file yet: task memory '
                                      'not saved', throttle_duration_sec=30.0)
            return
        try:
            attach_to_map_file(path, self._cb, self.cfg.arm)
        except (MemoryFileError, OSError) as exc:
            self.get_logger().error(f'saving the task memory to {path} failed: {exc}')

    def _send(self, motor: np.ndarray) -> None:
        try:
            if self._pressure:
                msg = convert.pressures_to_msg(convert.motor_to_pressures(
                    motor, self.cfg.stiffness_kpa, self.cfg.max_kpa))
            else:
                msg = convert.motor_to_msg(motor)
        except MessageError as exc:
            self.get_logger().error(f'not sending the command: {exc}')
            return
        self._pub.publish(msg)
        self._last_msg = msg
        if self._hold_timer is not None:
            self._hold_timer.reset()    # no wake-up while commands come faster than the hold

    def _on_hold(self) -> None:
        # The arm holds its posture only while commands keep coming (the servo bridge vents
        # after its watchdog timeout), so the last command is repeated between movements;
        # not while commands come faster than the hold (babbling): the timer restarts with
        # each command sent (`_send`), so it fires only once none went out for a period
        # (test/unit/ros/test_executor.py: the EventsExecutor honours the reset).
        if self._last_msg is not None:
            self._pub.publish(self._last_msg)


#: stamped views and answers kept for pairing: a few seconds of frames
_PAIRING_FRAMES = 64


def main(args: list[str] | None = None) -> int:
    return run(CerebellarCorrectorNode, args, name=NODE_NAME)


if __name__ == '__main__':
    sys.exit(main())
