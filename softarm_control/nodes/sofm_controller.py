"""`sofm_controller`: the sensory-motor map as a node (thin: messages in, map calls, messages out).

    sofm_controller --ros-args --params-file config/<arm>.yaml [-p use_sim_time:=true]

Modes (service `sofm_controller/set_babble`, std_srvs/SetBool: true = babble, false = reach):

- babble: publish a random command on `motor_command` (one message per babbling step), wait
  until the arm has settled on `joint_states` (every joint slower than `settle_velocity` for
  `settle_hold_s`, after it was seen moving, all in the node's clock: sim time with
  use_sim_time), then take `camera/<cam>/hand_px` of every camera with an image stamp newer
  than the settle point, and learn (`SensoryMotorMap.train_step`). A settle that takes longer
  than `settle_timeout_s` is taken as settled (counted in the log); a hand not seen in every
  camera within `observe_timeout_s` skips the update (counted).
- babble with the camera trigger (`use_trigger`, when a simulator subscribes
  `camera/trigger`): publish a trigger, then the command; the simulator captures the state
  at rest after that command (the same settle criterion, there at every physics state),
  publishes that state on joint_states, its stamp on `camera/captured`, then its frames;
  learn from the hand pixels of every camera and the Theta of exactly that stamp. No
  joint_states stream is needed meanwhile, so the simulator runs through the movement.
  With `babble_ahead`, the next command goes out as soon as the capture is taken, while
  its frames render, travel and are detected: steps are still learned in order, each from
  its own capture. Waits are in wall time (`trigger_timeout_s` without a capture: trigger
  and command once more, then the step is skipped; a capture without the hand's pixels in
  every camera within `observe_timeout_s`, or with a later frame's from the cameras that
  missed it: the hand was not seen, the step is skipped; both counted).
- every finished babbling step is reported on `sofm_controller/babble_step`
  (`softarm_msgs.babble.BabbleStepEvent`: the stamp of its view, learned or skipped, and
  the hand's pixels of that view): the experiment counts steps by these, not by the
  commands, and records the babbling workspace's pixels from them.
- the mode on `sofm_controller/babbling` (std_msgs/Bool, latched, at start and on every
  set_babble): the corrector passes V_s through while it is true.
- reach: answer the newest complete set of `camera/<cam>/target_px` (every camera, the same
  image stamp) with V_s on `motor_command` (paper eq. 3), and with the same command stamped
  with that frame's image stamp on `sofm_controller/answer` (sensor_msgs/JointState,
  `convert.answer_to_msg`): which target a V_s answers, as motor_command carries no stamp.
- corrected reach (`corrected`, service `sofm_controller/set_corrected`; the map needs local
  linear maps, `map.llm`): a new target (farther than `target_tolerance` in r from the
  current one) starts a `learning.reaching.CorrectedReach`: V_s plus the local linear term,
  then after the arm is at rest (the babbling's settle detection, or the camera trigger) the
  hand's pixels give a visually guided correction, up to `corrections` of them or until the
  observed error is within `correction_tolerance` (with `correction_keep_best`, the K-th is
  viewed too and the reach goes back to the command seen closest to the target when a
  correction made it worse); then one report on `sofm_controller/reach`
  (diagnostic_msgs/DiagnosticStatus, `convert.reach_to_msg`). Target frames of the same
  target are answered with the reach's current command.

Per docs/design.md only `motor_command` is this node's output; the cerebellar_corrector passes it
to `joint_command` / `pressure_command`. For testing without the corrector, `direct_output:
true` also publishes each command on `joint_command` (position-servo arms only: the softarm
simulator takes `pressure_command` and ignores it).

`camera/<cam>/lattice_px` (latched, every `lattice_period_s` while the map changes): the
map's visual prototypes w_j^r in each camera's pixels, lattice-shaped (the live view draws
the map unfolding over the image).

Services `sofm_controller/save` and `sofm_controller/load` (std_srvs/Trigger) write / read
`map_file`; a `map_file` that exists at start is loaded. `sofm_controller/new_map`
(std_srvs/Trigger) drops the map in memory and the babbling session and makes a fresh,
untrained map (at once, or at the first joint_states if the joint count is not known yet;
`map_file` is untouched): the untrained baseline, without a babbling step that a fast
simulator may settle and the map learn before babbling is switched off again. With `autosave_every` N > 0 the map
is saved to `map_file` after every N babbling steps, with the babbling session (RNG state,
counts; `learning.babbling.BabbleSession`): a node restarted after a crash with the same
parameters loads it and babbles on from the last autosave, with the commands, step count and
schedules an uninterrupted run would have had (at most N steps are lost). Pixel coordinates are normalized by
each camera's `camera_info` size (the map is trained on normalized r).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Empty, Float64MultiArray, Header
from std_srvs.srv import SetBool, Trigger

from softarm_control.learning.babbling import BabbleSession
from softarm_control.learning.pairing import remember, remember_view
from softarm_control.learning.reaching import CorrectedReach
from softarm_control.learning.sofm import MapDims, MapFileError, SensoryMotorMap
from softarm_control.params.sofm_controller import NODE_NAME, SofmControllerConfig
from softarm_control.ros.camera_info import CameraInfoCache
from softarm_control.ros.runtime import declare_config, health, qos_profile, run
from softarm_control.ros.throttled import ThrottledWarnings
from softarm_control.vision.observation import normalize_pixels
from softarm_core.config import ConfigError
from softarm_msgs import convert, names, qos
from softarm_msgs.babble import BabbleStepEvent, format_view
from softarm_msgs.errors import MessageError
from softarm_msgs.reach import ReachEvent


class BabbleStep:
    """Where one command awaiting its view at rest is (a babbling step, or a corrected reach's
    movement): commanded -> moving -> settled -> seen (times in ns)."""

    def __init__(self, motor: np.ndarray, sent_ns: int) -> None:
        self.motor = motor
        self.sent_ns = sent_ns
        self.moved = False
        self.still_since_ns: int | None = None
        self.settled_ns: int | None = None
        self.theta: np.ndarray | None = None
        self.timed_out = False
        self.triggered_wall: float | None = None   # monotonic s of the trigger, if triggered
        self.retriggered = False
        self.captured_wall: float | None = None    # monotonic s camera/captured came
        self.capture_ns: int | None = None         # stamp of its view (the capture's frames)


class SofmControllerNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.cfg = declare_config(self, SofmControllerConfig)
        cfg = self.cfg
        self._session = BabbleSession(cfg.babble_seed)
        self._babbling = cfg.mode == 'babble'
        self._map: SensoryMotorMap | None = None
        self._joint_names: list[str] | None = None
        self._theta: np.ndarray | None = None
        self._theta_ns = -1                    # stamp of self._theta
        self._update_s = 0.0                   # wall s in train_step (progress line)
        self._updates = 0
        self._hand: dict[str, tuple[np.ndarray, int]] = {}
        self._target: dict[str, tuple[np.ndarray, int]] = {}
        self._answered_stamp: int | None = None
        self._step: BabbleStep | None = None
        # Babbling ahead: captured steps awaiting their hand pixels, oldest first (at most
        # two: the next command goes out while one is seen), and what came by stamp.
        self._viewing: list[BabbleStep] = []
        self._hand_at: dict[int, dict[str, np.ndarray]] = {}
        self._theta_at: dict[int, np.ndarray] = {}
        self._capture_floor_ns = -1            # stamp of the newest capture
        self._corrected = cfg.corrected
        self._reach: CorrectedReach | None = None
        self._reaches = 0
        self._reach_started = 0
        self._map_asked = False                # new_map before the joint count was known
        if cfg.map_file and Path(cfg.map_file).is_file():
            # An existing map_file is where an interrupted session left off (autosave): the
            # map, its schedules' step count, the babbling RNG and counts all continue.
            try:
                self._map = SensoryMotorMap.load(cfg.map_file, arm=cfg.arm)
                self._session = BabbleSession.from_map(self._map, cfg.babble_seed)
            except ValueError as exc:        # MapFileError, or a bad resume state
                raise ConfigError(f'map_file: {exc}') from None
            self.get_logger().info(f'loaded {self._describe()} from {cfg.map_file}; '
                                   f'{self._describe_session()}')

        self._warnings = ThrottledWarnings(self.get_logger())
        self._cameras = CameraInfoCache(self, cfg.cameras, self._warnings)
        state_qos, command_qos = qos_profile(qos.STATE), qos_profile(qos.COMMAND)
        self._motor_pub = health(self).publisher(Float64MultiArray, names.MOTOR_COMMAND,
                                                command_qos)
        self._joint_pub = health(self).publisher(Float64MultiArray, names.JOINT_COMMAND,
                                                command_qos) if cfg.direct_output else None
        self._trigger_pub = health(self).publisher(Empty, names.CAMERA_TRIGGER, command_qos)
        self._answer_pub = health(self).publisher(JointState, names.SOFM_ANSWER, command_qos)
        self._reach_pub = health(self).publisher(DiagnosticStatus, names.SOFM_REACH,
                                                qos_profile(qos.EVENTS))
        self._babble_pub = health(self).publisher(DiagnosticStatus, names.SOFM_BABBLE_STEP,
                                                 qos_profile(qos.EVENTS))
        # The mode, latched: the corrector passes V_s through while babbling and listens to
        # nothing else meanwhile.
        self._mode_pub = health(self).publisher(Bool, names.SOFM_BABBLING,
                                               qos_profile(qos.LATCHED))
        self._mode_pub.publish(Bool(data=self._babbling))
        self.create_subscription(JointState, names.JOINT_STATES, self._on_joint_states, state_qos)
        self.create_subscription(Header, names.CAMERA_CAPTURED, self._on_captured, command_qos)
        for cam in cfg.cameras:
            self.create_subscription(PointStamped, names.pixel_point(cam, 'hand'),
                                     lambda m, c=cam: self._on_pixel(self._hand, c, m), state_qos)
        # target_px only while reaching: babbling answers no target, and every camera's
        # target_px was a message per step for nothing (`_listen_targets`)
        self._target_subs: list = []
        self._listen_targets(not self._babbling)
        # The map's visual prototypes on each camera's image (for the live view), latched.
        self._lattice_pubs = {cam: health(self).publisher(Float64MultiArray, names.lattice_px(cam),
                                                         qos_profile(qos.LATCHED))
                              for cam in cfg.cameras}
        self._lattice_shown: tuple[int, int] | None = None
        if cfg.lattice_period_s > 0:
            self.create_timer(cfg.lattice_period_s, self._publish_lattice)
        self.create_service(SetBool, names.SOFM_SET_BABBLE, self._on_set_babble)
        self.create_service(SetBool, names.SOFM_SET_CORRECTED, self._on_set_corrected)
        # trigger waits are in wall time: simulated time runs on during a capture
        self.create_timer(0.05, self._check_trigger, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_service(Trigger, names.SOFM_SAVE, self._on_save)
        self.create_service(Trigger, names.SOFM_LOAD, self._on_load)
        self.create_service(Trigger, names.SOFM_NEW_MAP, self._on_new_map)
        self.get_logger().info(
            f'{cfg.arm}: mode {cfg.mode}, cameras {list(cfg.cameras)}, lattice '
            f'{list(cfg.map.lattice)}, direct_output {cfg.direct_output}, corrected reach '
            f'{cfg.corrected} (up to {cfg.corrections} corrections)')

    # --- helpers -----------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _describe(self) -> str:
        m = self._map
        return 'no map yet' if m is None else (
            f'map {"x".join(map(str, m.shape))} ({m.n_neurons} neurons, '
            f'{"llm" if m.jacobians is not None else "basic"}, {m.t} steps learned)')

    def _describe_session(self) -> str:
        c = self._session.counts
        return (f'babbling continues at step {c.steps} ({c.updates} updates, hand unseen '
                f'{c.unseen}, settle timeouts {c.unsettled})' if c.steps else
                'no babbling steps recorded')

    def _ensure_map(self) -> SensoryMotorMap | None:
        """The map; a fresh one once joint_states told the joint count."""
        if self._map is None and self._joint_names is not None:
            n = len(self._joint_names)
            dims = MapDims(self.cfg.arm, 2 * len(self.cfg.cameras), n, n)
            self._map = SensoryMotorMap(self.cfg.map, dims)
            self.get_logger().info(f'new {self._describe()}')
        return self._map

    def _visual(self, pixels: dict[str, tuple[np.ndarray, int]]) -> np.ndarray | None:
        """r from per-camera pixels, or None while a camera's size is unknown."""
        if not self._cameras.ready():
            self._warnings.warn('camera_info', 'waiting for camera_info of every camera')
            return None
        uv = np.array([pixels[cam][0] for cam in self.cfg.cameras])
        return normalize_pixels(uv, self._cameras.sizes())

    def _publish(self, motor: np.ndarray) -> None:
        msg = convert.motor_to_msg(motor)
        self._motor_pub.publish(msg)
        if self._joint_pub is not None:
            self._joint_pub.publish(msg)

    def _publish_lattice(self) -> None:
        """`camera/<cam>/lattice_px`: w_j^r in pixels, when the map has changed."""
        smap = self._map
        if smap is None or not self._cameras.ready():
            return
        shown = (id(smap), smap.t)
        if shown == self._lattice_shown:
            return
        self._lattice_shown = shown
        cams = self.cfg.cameras
        px = smap.weights[:, :smap.dims.n_visual].reshape(-1, len(cams), 2) \
            * np.asarray(self._cameras.sizes(), dtype=np.float64)        # (N, cameras, 2)
        for i, cam in enumerate(cams):
            self._lattice_pubs[cam].publish(
                convert.lattice_to_msg(px[:, i].reshape(smap.shape + (2,))))

    # --- callbacks ---------------------------------------------------------------------------

    def _on_pixel(self, store: dict, cam: str, msg: PointStamped) -> bool:
        try:
            store[cam] = convert.pixel_from_msg(msg)
        except MessageError as exc:
            obj = 'hand' if store is self._hand else 'target'
            self._warnings.ignoring(names.pixel_point(cam, obj), exc)
            return False
        if store is self._hand:
            uv, stamp = store[cam]
            remember_view(self._hand_at, stamp, cam, uv)
            if self._viewing:
                self._resolve_views()
            if self._step is not None:
                self._advance()
        return True

    def _on_target(self, cam: str, msg: PointStamped) -> None:
        if not self._on_pixel(self._target, cam, msg) or self._babbling:
            return
        stamps = {self._target[c][1] for c in self.cfg.cameras if c in self._target}
        if len(stamps) != 1 or len(self._target) < len(self.cfg.cameras):
            return                      # not every camera has seen this frame yet
        stamp = stamps.pop()
        if stamp == self._answered_stamp:
            return
        smap = self._map
        r = self._visual(self._target)
        if smap is None or r is None:
            self._warnings.warn('no map', 'target seen but no map yet (babble or load one)')
            return
        self._answered_stamp = stamp
        if not self._corrected:
            theta = self._theta if smap.config.reach_posture_weight > 0 else None
            command = smap.reach(r, theta, linear=False)
            self._publish(command)
        elif self._reach is not None and \
                np.linalg.norm(r - self._reach.r_target) <= self.cfg.target_tolerance:
            command = self._reach.command           # the same target: the current answer
            self._publish(command)
        else:
            command = self._start_reach(smap, r)
        # which frame that command answers (motor_command has no stamp)
        self._answer_pub.publish(convert.answer_to_msg(command, stamp))

    def _on_captured(self, msg: Header) -> None:
        """camera/captured: the simulator took a triggered capture stamped header.stamp. A
        triggered step takes the hand pixels and the joint state of exactly that stamp (a
        frame stamped after the trigger may still be a periodic one, rendered before the
        simulator saw the trigger); a babbling step waits for them among `_viewing`."""
        try:
            stamp = convert.valid_stamp_ns(msg.stamp, 'camera/captured stamp')
        except MessageError as exc:
            self._warnings.ignoring(names.CAMERA_CAPTURED, exc)
            return
        step = self._step
        if step is None or step.triggered_wall is None or step.capture_ns is not None \
                or stamp <= step.settled_ns:
            return                       # none awaited (an earlier trigger's, a re-sent one)
        self._captured(step, stamp)

    def _captured(self, step: BabbleStep, stamp_ns: int) -> None:
        """The capture of `step` was taken (frames stamped `stamp_ns`). A babbling step waits
        for its pixels among `_viewing`; with `babble_ahead` the next command goes out now,
        so the simulator settles and renders it while this one is detected and learned."""
        step.captured_wall, step.capture_ns = time.monotonic(), stamp_ns
        self._capture_floor_ns = max(self._capture_floor_ns, stamp_ns)
        if self._babbling:
            self._viewing.append(step)
            self._step = None
            self._resolve_views()
            self._babble_on()
        else:
            self._advance()

    def _resolve_views(self) -> None:
        """Babbling with the trigger: finish the captured steps in order, each learned from the hand
        pixels and the joint state of its own capture's stamp; skipped (hand not seen) once
        every camera that has not seen the hand there sent the hand of a later frame (a
        camera's pixels come in frame order), or observe_timeout_s after its frames."""
        cams = self.cfg.cameras
        while self._viewing:
            step = self._viewing[0]
            s = step.capture_ns
            view = self._view_at(s)
            if view is not None:
                self._viewing.pop(0)
                step.theta = view[1]
                self._finish_step(step, view[0])
                continue
            missing = [cam for cam in cams if cam not in self._hand_at.get(s, {})]
            later = bool(missing) and all(
                any(t > s and cam in got for t, got in self._hand_at.items())
                for cam in missing)
            if later or time.monotonic() - step.captured_wall >= self.cfg.observe_timeout_s:
                self._viewing.pop(0)
                self._finish_step(step, None)
                continue
            return

    def _view_at(self, stamp_ns: int | None) -> tuple[np.ndarray, np.ndarray] | None:
        """(r, Theta) of the frames stamped `stamp_ns`: the hand pixels of every camera and
        the joint state of that stamp, or None while one of them (or a camera's size) is
        missing."""
        if stamp_ns is None:
            return None
        seen = self._hand_at.get(stamp_ns, {})
        theta = self._theta_at.get(stamp_ns)
        if theta is None or any(cam not in seen for cam in self.cfg.cameras):
            return None
        r = self._visual({cam: (seen[cam], stamp_ns) for cam in self.cfg.cameras})
        return None if r is None else (r, theta)

    def _babble_on(self) -> None:
        """Babbling: the next step, unless one awaits its capture, or one is being seen
        (two with `babble_ahead`)."""
        if self._babbling and self._step is None and \
                len(self._viewing) <= (1 if self.cfg.babble_ahead else 0):
            self._start_babble_step(self._now_ns())

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            names_ = self._joint_names or list(msg.name)
            position, velocity = convert.joint_state_from_msg(msg, names_)
        except MessageError as exc:
            self._warnings.ignoring(names.JOINT_STATES, exc)
            return
        self._joint_names = names_
        if self._map_asked:
            self._map_asked = False
            self._ensure_map()
        self._theta = position
        self._theta_ns = convert.stamp_to_ns(msg.header.stamp)
        remember(self._theta_at, self._theta_ns, position)
        if self._viewing:
            self._resolve_views()          # a capture's state may be what it waited for
        now = self._now_ns()
        step = self._step
        if step is None:
            self._babble_on()
            return
        if step.settled_ns is not None or step.triggered_wall is not None:
            self._advance()
            return
        cfg = self.cfg
        slow = bool(np.all(np.abs(velocity) < cfg.settle_velocity))
        if not slow:
            step.moved, step.still_since_ns = True, None
        elif step.still_since_ns is None and step.moved:
            step.still_since_ns = now
        held = step.still_since_ns is not None and \
            now - step.still_since_ns >= int(cfg.settle_hold_s * 1e9)
        if held or now - step.sent_ns >= int(cfg.settle_timeout_s * 1e9):
            step.timed_out = not held
            step.settled_ns, step.theta = now, position

    def _start_babble_step(self, now: int) -> None:
        if self._ensure_map() is None:
            return
        self._send_step(self._session.next_command(len(self._joint_names or ())), now)

    def _send_step(self, motor: np.ndarray, now: int) -> None:
        """Command `motor` and await the view of the arm at rest there."""
        step = self._step = BabbleStep(motor, now)
        self._hand.clear()
        if self.cfg.use_trigger and self._trigger_pub.get_subscription_count() > 0:
            # before the command: the capture is of the rest after the next command
            self._trigger_pub.publish(Empty())
            # frames of an earlier capture are never this one's (babbling ahead, the pixels
            # of the previous capture may come after this command, stamped after `now`)
            step.triggered_wall = time.monotonic()
            step.settled_ns = max(now, self._capture_floor_ns)
        self._publish(motor)

    def _check_trigger(self) -> None:
        """A triggered step whose frames did not come: trigger once more, then skip it. One
        whose frames came without the hand in every camera: skip it (hand unseen)."""
        if self._viewing:
            self._resolve_views()
        step = self._step
        if step is None or step.triggered_wall is None:
            return
        if step.captured_wall is not None:
            if time.monotonic() - step.captured_wall >= self.cfg.observe_timeout_s:
                self._finish_step(step, None)
            return
        if time.monotonic() - step.triggered_wall < self.cfg.trigger_timeout_s:
            return
        if not step.retriggered:     # the command again: the capture waits for one
            step.retriggered, step.triggered_wall = True, time.monotonic()
            self._trigger_pub.publish(Empty())
            self._publish(step.motor)
            return
        self._finish_step(step, None)

    def _advance(self) -> None:
        """Once every camera has a hand pixel from after the settle point: learn (babbling),
        or correct (a corrected reach)."""
        step, cfg = self._step, self.cfg
        if step is None or step.settled_ns is None:
            return
        if step.triggered_wall is not None:
            # a triggered reach: the pixels and the joint state of its capture's stamp
            view = self._view_at(step.capture_ns)
            if view is not None:
                step.theta = view[1]
                self._finish_step(step, view[0])
            return                       # else _check_trigger's timeouts
        fresh = all(cam in self._hand and self._hand[cam][1] > step.settled_ns
                    for cam in cfg.cameras)
        if fresh:
            r = self._visual(self._hand)
            if r is None:
                return
            step.capture_ns = max(self._hand[cam][1] for cam in cfg.cameras)
            self._finish_step(step, r)
        elif step.triggered_wall is None and \
                self._now_ns() - step.settled_ns >= int(cfg.observe_timeout_s * 1e9):
            self._finish_step(step, None)   # else wait for the cameras (triggered: _check_trigger)

    def _finish_step(self, step: BabbleStep, r_hand: np.ndarray | None) -> None:
        """The view at rest of the step's command came (r_hand), or will not (None)."""
        if self._step is step:
            self._step = None
        if not self._babbling:
            self._correct(r_hand, step.theta if step.theta is not None else self._theta)
            return
        if r_hand is not None:
            assert self._map is not None and step.theta is not None
            t0 = time.perf_counter()
            self._map.train_step(r_hand, step.theta, step.motor)
            self._update_s += time.perf_counter() - t0
            self._updates += 1
        self._finish_babble_step(step, learned=r_hand is not None)

    # --- corrected reaching --------------------------------------------------------------------

    def _start_reach(self, smap: SensoryMotorMap, r_target: np.ndarray) -> np.ndarray:
        """Begin the corrected reach of `r_target`; returns the command sent."""
        try:
            reach = CorrectedReach(smap, r_target, self._theta, self.cfg.corrections,
                                   self.cfg.correction_tolerance, self.cfg.correction_keep_best,
                                   self.cfg.correction_secant)
        except ValueError as exc:        # a map without local linear maps
            self._warnings.warn('corrected', f'no corrected reach: {exc}; answering V_s')
            command = smap.reach(r_target, None, linear=False)
            self._publish(command)
            return command
        self._reach, self._reaches = reach, self._reaches + 1
        self._reach_started = self._now_ns()
        if reach.done:
            self._publish(reach.command)
            self._report_reach()
        else:
            self._send_step(reach.command, self._now_ns())
        return reach.command

    def _correct(self, r_hand: np.ndarray | None, theta: np.ndarray | None) -> None:
        reach = self._reach
        if reach is None or reach.done or theta is None:
            return
        if not reach.observe(r_hand, theta):
            self._report_reach()
        elif reach.done:                 # the last command (correction or best): not viewed
            self._publish(reach.command)
            self._report_reach()
        else:
            self._send_step(reach.command, self._now_ns())

    def _report_reach(self) -> None:
        reach = self._reach
        assert reach is not None
        event = ReachEvent(self._reaches, reach.made, reach.observed_error(), self._reach_started,
                           self._now_ns())
        self._reach_pub.publish(convert.reach_to_msg(event))
        self.get_logger().info(event.describe())

    def _finish_babble_step(self, step: BabbleStep, learned: bool) -> None:
        cfg = self.cfg
        assert step.settled_ns is not None
        if not learned:
            last = {cam: self._hand[cam][1] - step.settled_ns for cam in cfg.cameras
                    if cam in self._hand}
            self.get_logger().debug(f'hand not seen by every camera in time after settling '
                                    f'(newest stamps - settle point, ns: {last})')
        n = self._session.finish_step(updated=learned, timed_out=step.timed_out)
        # the hand's pixels of the step's frames, every camera that saw it (a learned step's:
        # what the map learned from): the experiment records the workspace from these
        seen = self._hand_at.get(step.capture_ns, {}) if step.capture_ns else {}
        self._babble_pub.publish(convert.babble_step_to_msg(BabbleStepEvent(
            n, step.capture_ns or 0, learned, step.timed_out, format_view(seen))))
        c = self._session.counts
        if n % cfg.progress_every == 0:
            triggered = ' (triggered: the simulator counts them)' \
                if step.triggered_wall is not None else ''
            self.get_logger().info(
                f'babbling: {n} steps, {c.updates} updates, hand unseen {c.unseen}, settle '
                f'timeouts {c.unsettled}{triggered}; map update '
                f'{1e3 * self._update_s / max(1, self._updates):.2f} ms; {self._describe()}')
        if cfg.autosave_every and n % cfg.autosave_every == 0 and cfg.map_file:
            # The saved stream starts at the first command not finished (babbling ahead, it
            # may be out already): a resumed node sends exactly that command.
            try:
                self._save()
            except OSError as exc:
                self.get_logger().error(f'autosave to {cfg.map_file} failed: {exc}',
                                        throttle_duration_sec=30.0)
        self._babble_on()

    def _drop_views(self) -> None:
        """Steps in flight are dropped (mode switch, load): never learned, their commands
        stay drawn."""
        self._viewing.clear()
        self._hand_at.clear()
        self._theta_at.clear()
        self._session.abandon()

    # --- services ----------------------------------------------------------------------------

    def _listen_targets(self, on: bool) -> None:
        """Subscribe (on) or unsubscribe every camera's target_px; off, the target pixels
        go too (frames from before babbling are not of the target after it)."""
        if on and not self._target_subs:
            self._target_subs = [self.create_subscription(
                PointStamped, names.pixel_point(cam, 'target'),
                lambda m, c=cam: self._on_target(c, m), qos_profile(qos.STATE))
                for cam in self.cfg.cameras]
        elif not on:
            for sub in self._target_subs:
                self.destroy_subscription(sub)
            self._target_subs = []
            self._target.clear()

    def _on_set_babble(self, request: SetBool.Request, response: SetBool.Response):
        self._babbling = bool(request.data)
        self._step, self._reach = None, None
        self._drop_views()
        self._listen_targets(not self._babbling)
        self._mode_pub.publish(Bool(data=self._babbling))
        response.success = True
        response.message = f'{"babble" if self._babbling else "reach"}; {self._describe()}'
        self.get_logger().info(f'mode: {response.message}')
        return response

    def _on_set_corrected(self, request: SetBool.Request, response: SetBool.Response):
        self._corrected = bool(request.data)
        if not self._babbling:
            self._step, self._reach = None, None
        self._answered_stamp = None      # answer the next target frame in the new mode
        response.success = True
        response.message = (f'corrected reach, up to {self.cfg.corrections} corrections'
                            if self._corrected else 'reach with V_s')
        self.get_logger().info(f'mode: {response.message}')
        return response

    def _save(self) -> str:
        if self._map is None:
            raise MapFileError('nothing to save: no map yet')
        if not self.cfg.map_file:
            raise MapFileError('parameter map_file is empty')
        return str(self._session.attach(self._map).save(self.cfg.map_file))

    def _on_save(self, _request: Trigger.Request, response: Trigger.Response):
        try:
            response.message = self._save()
            response.success = True
            self.get_logger().info(f'saved {self._describe()} to {response.message}')
        except (MapFileError, OSError) as exc:
            response.success, response.message = False, str(exc)
            self.get_logger().error(f'save failed: {exc}')
        return response

    def _on_new_map(self, _request: Trigger.Request, response: Trigger.Response):
        if self._babbling:
            response.success = False
            response.message = 'babbling: switch to reach (set_babble false) before a new map'
            self.get_logger().error(f'new map refused: {response.message}')
            return response
        self._drop_views()
        self._step, self._reach, self._map = None, None, None
        self._session = BabbleSession(self.cfg.babble_seed)
        self._map_asked = self._ensure_map() is None
        response.success = True
        response.message = ('a new map at the first joint_states (the joint count is not '
                            'known yet)' if self._map_asked else self._describe())
        self.get_logger().info(f'new_map: {response.message}')
        return response

    def _on_load(self, _request: Trigger.Request, response: Trigger.Response):
        try:
            if not self.cfg.map_file:
                raise MapFileError('parameter map_file is empty')
            smap = SensoryMotorMap.load(self.cfg.map_file, arm=self.cfg.arm)
            n_joints = len(self._joint_names) if self._joint_names else smap.dims.n_joints
            if smap.dims.n_visual != 2 * len(self.cfg.cameras) or smap.dims.n_joints != n_joints:
                raise MapFileError(f'{self.cfg.map_file}: map dimensions {smap.dims} do not fit '
                                   f'{len(self.cfg.cameras)} camera(s) and {n_joints} joints')
            session = BabbleSession.from_map(smap, self.cfg.babble_seed)
            self._drop_views()
            self._map, self._session, self._step = smap, session, None
            response.success, response.message = True, (f'loaded {self._describe()}; '
                                                         f'{self._describe_session()}')
            self.get_logger().info(response.message)
        except ValueError as exc:            # MapFileError, or a bad resume state
            response.success, response.message = False, str(exc)
            self.get_logger().error(f'load failed: {exc}')
        return response


def main(args: list[str] | None = None) -> int:
    return run(SofmControllerNode, args, name=NODE_NAME)


if __name__ == '__main__':
    sys.exit(main())
