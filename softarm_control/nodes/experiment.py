"""The `experiment` node: drives the paper's experiment through the graph and scores it.

It talks to the other nodes only through the contract (softarm_msgs.names): the services
`sofm_controller/set_babble`, `sofm_controller/new_map`, `sofm_controller/set_corrected`,
`sofm_controller/save`, `cerebellar_corrector/enable`, the target placement topic
`sim/set_target`, and it listens to the map's reports (`sofm_controller/answer`,
`babble_step`, `reach`: what its commands answer, babbling steps, corrected reaches), the
final command (`joint_command` or `pressure_command`: a movement has been commanded),
`camera/<cam>/target_px` (the target has been seen), `camera/<cam>/hand_px`, `joint_states`
(settling, in message time), the corrector's practice reports `cerebellar_corrector/practice` (task started, each
iteration, the outcome) and the ground truth `sim/hand`, `sim/target` (scoring only).
While babbling it takes only the step reports (they carry each step's pixels) and the hand:
the final command and the pixels topics are unsubscribed then. The phases, the scoring
and the results files are `softarm_control.experiment.procedure`; this module is the GraphPort over
DDS. With `scoring: cameras` (the real arm, `softarm_control.experiment.camera_scoring`)
there is no sim topic at all: the clock is joint_states' stamps, the hand is the stereo
cameras' `visual/hand`, the targets are virtual (the observed hands of held-out random
commands this node sends on `motor_command` before anything is learned, then shown to the
controllers as `camera/<cam>/target_px`), and with `truth_scene_file` (the emulated drive)
the true errors are written beside. A placed target that a camera does not see with the arm
where the last reach left it (the arm can hide it) is looked for once more after this node
has sent the arm to mid-range on `motor_command` (the corrector is disabled then and passes
it through), and noted. The procedure runs in a worker thread with blocking waits while the executor spins;
when it is done the node shuts the process down with exit code 0 (1 on failure).

    experiment --ros-args --params-file config/planar.yaml -p use_sim_time:=true \
        -p run_dir:=runs/x -p steps:=3000 -p targets:=20
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rcl_interfaces.srv import SetParameters
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from softarm_control.experiment.camera_scoring import (
    SCORED_BY,
    VIRTUAL_TARGETS,
    TruthLog,
    VirtualTarget,
    held_out_commands,
    load_virtual_targets,
    nearest,
    save_virtual_targets,
    truth_summary,
)
from softarm_control.experiment.procedure import (
    BabbleResume,
    ExperimentResults,
    PracticeReport,
    ReachOutcome,
    SettleDetector,
    WorkspaceTracker,
    distance_m,
    run_experiment,
)
from softarm_control.experiment.progress import Progress
from softarm_control.learning.pairing import remember, remember_view
from softarm_control.params.cerebellar_corrector import NODE_NAME as CORRECTOR_NODE
from softarm_control.params.experiment import NODE_NAME, ExperimentConfig
from softarm_control.ros.runtime import declare_config, health, qos_profile, run
from softarm_control.ros.throttled import ThrottledWarnings
from softarm_msgs import names, qos
from softarm_msgs.babble import BabbleStepEvent
from softarm_msgs.convert import (
    answer_from_msg,
    babble_step_from_msg,
    joint_state_from_msg,
    motor_to_msg,
    pixel_from_msg,
    point_from_msg,
    point_to_msg,
    practice_from_msg,
    reach_from_msg,
)
from softarm_msgs.errors import MessageError
from softarm_msgs.practice import PracticeEvent
from softarm_msgs.reach import ReachEvent


class GraphError(RuntimeError):
    """The graph did not do what the experiment needs; the text says what and where."""


class Stopped(Exception):
    """The node is shutting down (Ctrl-C)."""


#: How often a waiting worker looks again (the high-rate callbacks do not wake it).
POLL_S = 0.02
#: ... while babbling: it only redraws the progress then (each step's report woke it, and
#: the 50 Hz look as well: 100 wake-ups a second at the planar arm's 50 steps a second)
BABBLE_POLL_S = 0.2
#: Frames of a camera with the hand and without the placed target: that camera does not see it.
UNSEEN_AFTER_FRAMES = 3


class ExperimentNode(Node):
    """GraphPort over DDS; see the module docstring."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.cfg = declare_config(self, ExperimentConfig)
        self._warnings = ThrottledWarnings(self.get_logger())
        self.exit_code = 1
        self._cv = threading.Condition()
        self._stop = threading.Event()
        # latest observations (guarded by _cv)
        self._now_ns = 0                      # stamp of the newest joint_states (sim time)
        # Wall time each node the experiment depends on was last heard from (see _watch):
        # simulated time advancing (softarm_sim), pixels (target_detector), the map's reports
        # (sofm_controller), the final command (cerebellar_corrector).
        self._started = time.monotonic()
        self._heard: dict[str, float] = {}       # wall time each dependency was last heard
        self._silent: dict[str, float] = {}   # warned about as silent: heard last then
        self._hand: tuple[np.ndarray, int] | None = None
        self._target: tuple[np.ndarray, int] | None = None
        self._target_px_ns: dict[str, int] = {}
        self._hand_px: dict[str, np.ndarray] = {}
        self._answered_ns = -1                # newest target frame the map answered (stamp)
        self._babble_steps = 0                # the controller's babbling step reports
        self._babble_last = 0                 # the last report babble() records
        self._step_seen: BabbleStepEvent | None = None   # reported, its pixels still to come
        # what was observed by stamp, to pair each babbling step with its view
        self._hand_at: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}
        self._hand_px_at: dict[int, dict[str, np.ndarray]] = {}
        self._command: np.ndarray | None = None
        self._command_ns = 0                  # message time of the last change of the command
        self._settle: SettleDetector | None = None
        self._settled = False
        self._babble_workspace: WorkspaceTracker | None = None
        self.babble_hand_px: dict[str, list[np.ndarray]] = {}
        # the corrector's practice reports, each with the ground-truth hand when it came
        self._practice: list[tuple[PracticeEvent, np.ndarray | None]] = []
        self._reach_reports: list[ReachEvent] = []     # the map's corrected reaches, as reported

        state, command = qos_profile(qos.STATE), qos_profile(qos.COMMAND)
        # sim/hand carries the simulator's time (the stamp of every joint_states): it is the
        # experiment's clock. joint_states (settling) and sim/target (placement) come at the
        # same high rate and are only subscribed while needed, to spare the CPU the graph runs on.
        self._by_cameras = self.cfg.scoring == 'cameras'
        self._virtual: list[VirtualTarget] = []
        self._shown: int | None = None          # the virtual target shown to the controllers
        self._target_px_pubs: dict[str, object] = {}
        self._hand_px_ns: dict[str, int] = {}
        self._n_joints = 0
        self._home: np.ndarray | None = None
        self._truth: TruthLog | None = None
        self._truth_model = None
        self._phase = 'start'
        self._hand_truth: np.ndarray | None = None   # the true hand at the last visual/hand
        # the experiment's own commands (held-out postures, the way out of the cameras' view)
        # go where the map's go: the corrector passes them through while it is disabled
        self._motor_pub = health(self).publisher(Float64MultiArray, names.MOTOR_COMMAND, command)
        if self._by_cameras:
            self.create_subscription(PointStamped, names.visual_point('hand'), self._on_hand, state)
            self.create_subscription(JointState, names.JOINT_STATES, self._on_clock, state)
            self.create_timer(0.1, self._show_target, clock=Clock(clock_type=ClockType.STEADY_TIME))
        else:
            self.create_subscription(PointStamped, names.sim_point('hand'), self._on_hand, state)
            self._set_target = health(self).publisher(PointStamped, names.SIM_SET_TARGET, command)
        # The map is heard through what it says of its commands (sofm_controller/answer per
        # target frame, babble_step per step, reach per corrected reach), not motor_command
        # itself: one message less per babbling step (about 300 us of a core each here,
        # bench/results/graph-2026-12-22).
        self.create_subscription(JointState, names.SOFM_ANSWER, self._on_answer, command)
        # What only the reaching stages need (the final command, every camera's target_px)
        # is unsubscribed while babbling (`_hear_reaching`).
        self._final_sub = self._subscribe_final()
        self._pixel_subs: list = []           # every camera's target_px and hand_px
        self._babble_srv = self.create_client(SetBool, names.SOFM_SET_BABBLE)
        self._enable_srv = self.create_client(SetBool, names.CEREBELLAR_ENABLE)
        self._save_srv = self.create_client(Trigger, names.SOFM_SAVE)
        self._new_map_srv = self.create_client(Trigger, names.SOFM_NEW_MAP)
        self._corrected_srv = self.create_client(SetBool, names.SOFM_SET_CORRECTED)
        self.create_subscription(DiagnosticStatus, names.SOFM_REACH, self._on_reach_report,
                                 qos_profile(qos.EVENTS))
        self.create_subscription(DiagnosticStatus, names.SOFM_BABBLE_STEP, self._on_babble_step,
                                 qos_profile(qos.EVENTS))
        self.create_subscription(DiagnosticStatus, names.CEREBELLAR_PRACTICE, self._on_practice,
                                 qos_profile(qos.EVENTS))
        self._corrector_params = self.create_client(SetParameters,
                                                    f'/{CORRECTOR_NODE}/set_parameters')
        self._cameras: list[str] = []
        self._notes: list[str] = []
        self._results: ExperimentResults | None = None   # so far (see _checkpoint)
        self._jobs: list[tuple[Callable[[], object], list, threading.Event]] = []
        # The worker hands its jobs to the executor as tasks (`Executor.create_task`, which
        # both of rclpy's executors take from any thread and run at once: a 100 Hz poll kept
        # an idle node busy). No guard condition: the EventsExecutor takes none, and on the
        # Python executor, which rebuilds its wait set for every message, the node took 17 %
        # of a core while the corrector practised (6 % on the EventsExecutor).
        # A slow wall-clock timer stays as a net (jobs asked for before the node is added to
        # its executor; a sim-time timer never fires once /clock stops).
        self._jobs_net = self.create_timer(0.5, self._run_jobs,
                                           clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.finished = threading.Event()   # set when the experiment ended (runtime.run)
        self._worker = threading.Thread(target=self._main, name='experiment', daemon=True)
        self._worker.start()

    # --- callbacks (executor thread) -------------------------------------------------------

    def _on_joint_states(self, msg: JointState) -> None:
        try:
            _pos, vel = joint_state_from_msg(msg, list(msg.name))
        except MessageError as exc:
            self._warnings.ignoring(names.JOINT_STATES, exc)
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        with self._cv:
            self._advance(stamp)
            if self._settle is not None and not self._settled:
                # Settled only when the joints are still AND the command has not changed for
                # the hold time: a command ramp (interpolated movement) is not a rest.
                still = self._settle.update(stamp, vel)
                self._settled = still and stamp - self._command_ns >= self._settle.hold_ns
            # No notify at this rate (hundreds per second): the worker polls, see _wait.

    def _on_clock(self, msg: JointState) -> None:
        """cameras scoring: the bridge's joint_states are the clock (wall time)."""
        with self._cv:
            self._n_joints = len(msg.name)
            self._advance(msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec)

    def _true_hand(self) -> np.ndarray | None:
        """The emulator's true hand now (truth_scene_file), None without one."""
        if not self.cfg.truth_scene_file:
            return None
        from softarm_sim.emulated_camera import read_scene, scene_markers
        return scene_markers(self._truth_model, read_scene(self.cfg.truth_scene_file))['hand']

    def _show_target(self) -> None:
        """cameras scoring: the shown virtual target's pixels as every camera's target_px,
        one stamp for all (as a stereo frame), at 10 Hz."""
        with self._cv:
            shown = None if self._shown is None else self._virtual[self._shown]
        if shown is None or not self._target_px_pubs:
            return
        stamp = self.get_clock().now().nanoseconds
        for cam, pub in self._target_px_pubs.items():
            pub.publish(point_to_msg(np.append(shown.pixels[cam], 0.0), stamp,
                                     names.optical_frame(cam)))

    def _on_hand(self, msg: PointStamped) -> None:
        got = self._parse(msg, point_from_msg, names.visual_point('hand') if self._by_cameras
                          else names.sim_point('hand'))
        if got is None:
            return
        xyz, stamp = got
        truth = self._true_hand() if self._truth is not None and \
            self._babble_workspace is not None else None
        with self._cv:
            self._hand = (xyz, stamp)
            self._hand_truth = truth
            remember(self._hand_at, stamp, (xyz, truth))
            self._advance(stamp)
            waiting = self._step_seen
            if waiting is not None and waiting.stamp_ns == stamp:
                self._flush_step()

    def _advance(self, stamp: int) -> None:
        """Message time `stamp` seen (under the lock): only newer time counts as progress, so
        a simulator that keeps sending the same stamp is as stalled as a silent one."""
        if stamp > self._now_ns:
            self._now_ns = stamp
            self._heard['clock'] = time.monotonic()

    def _on_target(self, msg: PointStamped) -> None:
        got = self._parse(msg, point_from_msg, names.sim_point('target'))
        if got is None:
            return
        xyz, stamp = got
        with self._cv:
            self._target = (xyz, stamp)

    def _on_target_px(self, cam: str, msg: PointStamped) -> None:
        got = self._parse(msg, pixel_from_msg, names.pixel_point(cam, 'target'))
        if got is None:
            return
        _uv, stamp = got
        with self._cv:
            self._target_px_ns[cam] = max(stamp, self._target_px_ns.get(cam, 0))
            self._heard['pixels'] = time.monotonic()
            self._cv.notify_all()

    def _on_hand_px(self, cam: str, msg: PointStamped) -> None:
        got = self._parse(msg, pixel_from_msg, names.pixel_point(cam, 'hand'))
        if got is None:
            return
        uv, stamp = got
        with self._cv:
            self._hand_px[cam] = uv
            self._hand_px_ns[cam] = stamp
            remember_view(self._hand_px_at, stamp, cam, uv)
            self._heard['pixels'] = time.monotonic()

    def _on_answer(self, msg: JointState) -> None:
        """sofm_controller/answer: the map answered the target frame of this stamp."""
        try:
            _, stamp = answer_from_msg(msg, len(msg.position))
        except MessageError as exc:
            self._warnings.ignoring(names.SOFM_ANSWER, exc)
            return
        with self._cv:
            self._answered_ns = max(self._answered_ns, stamp)
            self._heard['motor'] = time.monotonic()
            self._cv.notify_all()

    def _on_babble_step(self, msg: DiagnosticStatus) -> None:
        """A babbling step finished: where it took the hand is the hand at the stamp of its
        view (the commands say nothing of that: babbling ahead, the next one is out before a
        step is seen), in the pixels the report carries."""
        event = self._parse(msg, babble_step_from_msg, names.SOFM_BABBLE_STEP)
        if event is None:
            return
        with self._cv:
            self._babble_steps += 1
            self._heard['motor'] = time.monotonic()
            babbling = self._babble_workspace is not None
            if babbling:
                self._flush_step()             # the one before: its hand had its time
                # The controller babbles on until set_babble(False) reaches it: a report
                # past the steps asked for is no step of this run's workspace.
                if self._babble_steps <= self._babble_last:
                    self._step_seen = event
                    if not event.learned or event.stamp_ns in self._hand_at:
                        self._flush_step()
            if not babbling or self._babble_steps >= self._babble_last:
                self._cv.notify_all()          # babbling, `babble` looks every BABBLE_POLL_S

    def _flush_step(self) -> None:
        """Record the reported step awaiting its hand (under the lock): the hand at its
        stamp and the pixels of its report. A learned step waits for the hand of that stamp
        (sim/hand or visual/hand may come after the report) until it or the next report
        comes."""
        event, workspace = self._step_seen, self._babble_workspace
        self._step_seen = None
        if event is None or workspace is None:
            return
        hand = self._hand_at.get(event.stamp_ns)
        if hand is None and self._hand is not None:
            hand = (self._hand[0], self._hand_truth)   # no view: where it is now
        px = {cam: np.asarray(uv, dtype=np.float64) for cam, uv in event.pixels().items()}
        seen = bool(self._cameras) and all(c in px for c in self._cameras)
        workspace.record(None if hand is None else hand[0],
                         np.concatenate([px[c] for c in self._cameras]) if seen else None)
        if self._truth is not None and hand is not None and hand[1] is not None:
            # the true hand where the cameras triangulated it: the true extent of the
            # workspace the cameras observed
            self._truth.workspace.add(hand[1])
        for cam, uv in px.items():
            self.babble_hand_px.setdefault(cam, []).append(uv)

    def _parse(self, msg: Any, parse: Callable[[Any], Any], topic: str) -> Any:
        """What `parse` reads from `msg`, or None for a bad message (warned about, per topic)."""
        try:
            return parse(msg)
        except MessageError as exc:
            self._warnings.ignoring(topic, exc)
            return None

    def _on_practice(self, msg: DiagnosticStatus) -> None:
        event = self._parse(msg, practice_from_msg, names.CEREBELLAR_PRACTICE)
        if event is None:
            return
        with self._cv:
            hand = None if self._hand is None else self._hand[0].copy()
            self._practice.append((event, hand))
            self._cv.notify_all()

    def _on_reach_report(self, msg: DiagnosticStatus) -> None:
        event = self._parse(msg, reach_from_msg, names.SOFM_REACH)
        if event is None:
            return
        with self._cv:
            self._reach_reports.append(event)
            self._heard['motor'] = time.monotonic()
            self._cv.notify_all()

    def _on_final_command(self, msg: Float64MultiArray) -> None:
        data = np.asarray(msg.data, dtype=np.float64)
        with self._cv:
            self._heard['final'] = time.monotonic()
            if self._command is None or data.shape != self._command.shape \
                    or not np.allclose(data, self._command, atol=1e-9):
                self._command = data
                self._command_ns = self._now_ns
                self._settled = False
            self._cv.notify_all()

    # --- subscriptions made and destroyed in the executor's thread ---------------------------

    def _in_executor(self, fn: Callable[[], object]) -> object:
        """Run fn() in the executor's thread (between its waits) and return its result:
        rclpy does not allow destroying a subscription the executor may be waiting on."""
        done = threading.Event()
        box: list[object] = []
        with self._cv:
            self._jobs.append((fn, box, done))
        executor = self.executor
        if executor is not None:
            executor.create_task(self._run_jobs)
        deadline = time.monotonic() + self.cfg.stall_timeout_s
        while not done.wait(0.05):
            if self._stop.is_set() or not rclpy.ok(context=self.context):
                raise Stopped()
            if time.monotonic() > deadline:
                raise GraphError(f'the executor did not run a job for {self.cfg.stall_timeout_s:.0f} '
                                 's (the experiment node itself is stuck)')
        if isinstance(box[0], BaseException):
            raise box[0]
        return box[0]

    def _run_jobs(self) -> None:
        with self._cv:
            jobs, self._jobs = self._jobs, []
        for fn, box, done in jobs:
            try:
                box.append(fn())
            except Exception as exc:  # noqa: BLE001 - handed to the waiting worker
                box.append(exc)
            done.set()

    def _subscribe(self, msg_type: type, topic: str, callback: Callable) -> object:
        return self._in_executor(lambda: self.create_subscription(
            msg_type, topic, callback, qos_profile(qos.STATE)))

    def _unsubscribe(self, sub: object) -> None:
        self._in_executor(lambda: self.destroy_subscription(sub))

    def _subscribe_final(self) -> object:
        """The final command's subscription (made at start, and again after babbling in the
        executor's thread)."""
        return self.create_subscription(Float64MultiArray, names.command_topic(self.cfg.arm),
                                        self._on_final_command, qos_profile(qos.COMMAND))

    def _subscribe_pixels(self) -> None:
        self._pixel_subs = [
            self._subscribe(PointStamped, names.pixel_point(cam, obj),
                            lambda m, c=cam, f=on: f(c, m))
            for cam in self._cameras
            for obj, on in (('target', self._on_target_px), ('hand', self._on_hand_px))]

    #: how long a final command subscription made again may take to match the corrector
    MATCH_TIMEOUT_S = 10.0

    def _hear_reaching(self, on: bool) -> None:
        """Unsubscribe (off) or subscribe again (on) what only the reaching stages need:
        the final command and every camera's target_px and hand_px (babble_step carries the
        hand's pixels of each step). Babbling, they were 3 of the 5 messages a step this node
        took on the planar arm (5 of 7 on the SoftArm), about 300 us of a core each here
        (bench/results/graph-2026-12-22). Subscribed again, this returns once the final
        command's subscription has matched its publisher (the topic is volatile: a command
        sent before that would never reach it), or after MATCH_TIMEOUT_S with a warning."""
        if not on:
            for sub in [self._final_sub, *self._pixel_subs]:
                if sub is not None:
                    self._unsubscribe(sub)
            self._final_sub, self._pixel_subs = None, []
            return
        if self._final_sub is None:
            self._final_sub = self._in_executor(self._subscribe_final)
        if not self._pixel_subs:
            self._subscribe_pixels()
        deadline = time.monotonic() + self.MATCH_TIMEOUT_S
        while self._final_sub.get_publisher_count() == 0:
            if self._stop.is_set() or not rclpy.ok(context=self.context):
                raise Stopped()
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f'{names.command_topic(self.cfg.arm)}: subscribed again after babbling, '
                    f'no publisher matched in {self.MATCH_TIMEOUT_S:.0f} s; going on')
                return
            time.sleep(0.01)

    # --- waiting ---------------------------------------------------------------------------

    #: Each watched dependency: (what is heard, what its silence means, the likely cause).
    _WATCHED = {
        'clock': ('simulated time', 'simulated time stopped (no newer joint_states or '
                  'sim/hand)', 'has softarm_sim (or the servo bridge) stopped?'),
        'pixels': ('target_detector', 'no camera/*/hand_px or target_px',
                   'has target_detector stopped?'),
        'motor': ('sofm_controller', 'no answer, babble_step or reach report',
                  'has sofm_controller stopped?'),
        'final': ('cerebellar_corrector', 'no joint_command / pressure_command',
                  'has cerebellar_corrector stopped?'),
    }

    #: What each dependency is heard on.
    _SOURCE = {'clock': 'joint_states, sim/hand', 'pixels': 'camera/*/hand_px, target_px',
               'motor': 'sofm_controller/answer, babble_step, reach',
               'final': 'joint_command / pressure_command'}

    def _wait(self, ready: Callable[[], bool], what: str, sim_timeout_s: float | None = None,
              watch: tuple[str, ...] = (), poll_s: float = POLL_S) -> bool:
        """Until ready() (called under the lock). False at the timeout: `sim_timeout_s` of
        message time AND `min_wait_s` of wall time (the cameras' frames come at the renderer's
        wall-clock pace, however fast the simulator runs). Simulated time, the detector's
        pixels (once the cameras are known) and the dependencies in `watch` ('motor',
        'final': heard from this wait on) are watched in wall time: see _watch."""
        keys = ('clock', *(('pixels',) if self._cameras else ()), *watch)
        with self._cv:
            begun = time.monotonic()
            deadline = None if sim_timeout_s is None else self._now_ns + int(sim_timeout_s * 1e9)
            wall_deadline = begun + self.cfg.min_wait_s
            while not ready():
                if self._stop.is_set() or not rclpy.ok(context=self.context):
                    raise Stopped()
                wall = time.monotonic()
                if deadline is not None and self._now_ns >= deadline and wall >= wall_deadline:
                    return False
                self._watch(what, keys, watch, begun, wall)
                self._cv.wait(poll_s)
            self._watch(what, keys, watch, begun, time.monotonic())
            return True

    def _watch(self, what: str, keys: tuple[str, ...], fresh: tuple[str, ...], begun: float,
               wall: float) -> None:
        """Under the lock: a dependency silent for `silence_warn_s` wall gets a warning (and
        another when it is back); silent for `stall_timeout_s`, GraphError naming it. The
        `fresh` ones count as heard at `begun` (they speak only when asked, e.g. the map
        commands only while babbling)."""
        cfg = self.cfg
        for key in keys:
            never = key not in self._heard
            heard = self._heard.get(key, self._started if key == 'clock' else begun)
            if key in fresh:
                heard = max(heard, begun)
            silent = wall - heard
            who, text, hint = self._WATCHED[key]
            if never:     # not stopped: not heard yet (a node starting, discovery under way)
                text = f'no {self._SOURCE[key]} heard yet'
            if silent > cfg.stall_timeout_s:
                clock_silent = wall - self._heard.get('clock', self._started)
                if key != 'clock' and clock_silent > cfg.silence_warn_s:
                    # Stopped simulated time silences every node downstream: name the cause.
                    key, silent = 'clock', clock_silent
                    who, text, hint = self._WATCHED[key]
                raise GraphError(f'{what}: {text} for {silent:.0f} s ({hint})')
            if silent > cfg.silence_warn_s and key not in self._silent:
                self._silent[key] = heard
                self.get_logger().warning(f'{what}: {text} for {silent:.1f} s ({hint}); '
                                          f'failing after {cfg.stall_timeout_s:.0f} s')
            elif silent <= cfg.silence_warn_s and key in self._silent:
                gap = heard - self._silent.pop(key)
                self.get_logger().warning(f'{what}: {who} back after {gap:.1f} s of silence; '
                                          'going on')

    def _call(self, client, request, what: str,
              verdict: Callable[[object], tuple[bool, str]] = lambda r: (r.success, r.message)):
        # In short slices: a stop (the script stopping the graph) is seen at once, not after
        # service_timeout_s, so the results so far are written before the process ends.
        deadline = time.monotonic() + self.cfg.service_timeout_s
        while not client.wait_for_service(timeout_sec=0.1):
            if self._stop.is_set():
                raise Stopped()
            if time.monotonic() > deadline:
                raise GraphError(f'service {client.srv_name} not available after '
                                 f'{self.cfg.service_timeout_s:.0f} s ({what})')
        future = client.call_async(request)
        deadline = time.monotonic() + self.cfg.service_timeout_s
        while not future.done():
            if self._stop.is_set():
                raise Stopped()
            if time.monotonic() > deadline:
                raise GraphError(f'service {client.srv_name} did not answer ({what})')
            time.sleep(0.01)
        response = future.result()
        ok, message = verdict(response)
        if not ok:
            raise GraphError(f'service {client.srv_name} refused ({what}): {message}')
        return response

    # --- GraphPort ---------------------------------------------------------------------------

    def sim_time_ns(self) -> int:
        with self._cv:
            return self._now_ns

    def set_babble(self, on: bool) -> None:
        self._call(self._babble_srv, SetBool.Request(data=on), f'babble {on}')

    def set_corrected(self, on: bool) -> None:
        self._call(self._corrected_srv, SetBool.Request(data=on), f'corrected reach {on}')

    def set_cerebellar(self, on: bool) -> None:
        self._call(self._enable_srv, SetBool.Request(data=on), f'cerebellar stage {on}')

    def save_map(self) -> str:
        return self._call(self._save_srv, Trigger.Request(), 'save the map').message

    def set_corrector_extent(self, extent_px: float, extent_m: float) -> None:
        request = SetParameters.Request(parameters=[
            Parameter('workspace_extent_px', value=float(extent_px)).to_parameter_msg(),
            Parameter('workspace_extent_m', value=float(extent_m)).to_parameter_msg()])
        what = f'workspace_extent_px {extent_px:.1f}, workspace_extent_m {extent_m:.4f}'
        self._call(self._corrector_params, request, what,
                   verdict=lambda r: (all(x.successful for x in r.results),
                                      '; '.join(x.reason for x in r.results)))
        self.get_logger().info(f'{CORRECTOR_NODE}: {what}')

    def prime_map(self) -> None:
        """sofm_controller makes a fresh, untrained map (`new_map`), with no babbling step:
        a step commanded to make the map, with the camera trigger and a fast simulator, was
        settled and learned before babbling was switched off again (4 steps in one CI run:
        the 'untrained' map and every stage after it differed from run to run)."""
        self._call(self._new_map_srv, Trigger.Request(), 'a new untrained map')

    def babble(self, steps: int, workspace: WorkspaceTracker) -> int:
        with self._cv:
            start = self._babble_steps
            self._babble_last = start + steps
            self._babble_workspace = workspace
        bar = Progress(steps, 'babbling', interval_s=BABBLE_POLL_S)
        self._hear_reaching(False)
        self.set_babble(True)
        try:
            while True:
                with self._cv:
                    done = self._babble_steps - start
                bar.update(min(done, steps), f'sim {self.sim_time_ns() / 1e9:.0f} s')
                if done >= steps:       # one report per finished step (sofm_controller)
                    break
                redraw = time.monotonic() + BABBLE_POLL_S
                self._wait(lambda: self._babble_steps - start >= steps
                           or time.monotonic() >= redraw, 'babbling', watch=('motor',),
                           poll_s=BABBLE_POLL_S)
        finally:
            with self._cv:
                self._flush_step()
                self._babble_workspace = None
            bar.close()
            self.set_babble(False)
        self._hear_reaching(True)       # not after a failure: the experiment ends then
        return done

    def _home_command(self) -> np.ndarray:
        """(m,) every motor at mid-range: the arm clear of most of the workspace."""
        if self._home is None:
            from softarm_sim.arms import make_arm
            self._home = np.full(make_arm(self.cfg.arm).n_motors, 0.5)
        return self._home

    def _place_target(self, target: np.ndarray) -> int:
        """Move the simulator's target; returns the stamp of the first sim/target there.
        cameras scoring: show the virtual target at `target` instead; returns now."""
        if self._by_cameras:
            i = nearest(self._virtual, target)
            stamp = self.get_clock().now().nanoseconds
            with self._cv:
                self._shown = i
                self._target = (self._virtual[i].point.copy(), stamp)
            self._show_target()
            return stamp
        with self._cv:
            self._target = None           # only a sample from this subscription counts
        sub = self._subscribe(PointStamped, names.sim_point('target'), self._on_target)
        try:
            return self._await_target(target)
        finally:
            self._unsubscribe(sub)

    def _await_target(self, target: np.ndarray) -> int:
        tol = self.cfg.target_tolerance_m
        sent_wall = -np.inf
        begun = time.monotonic()
        while True:
            now = time.monotonic()
            if now - sent_wall > 1.0:       # resend: a sample may be lost before matching
                self._set_target.publish(point_to_msg(target, self.sim_time_ns(),
                                                      names.WORLD_FRAME))
                sent_wall = now
            ok = self._wait(lambda: self._target is not None
                            and float(np.linalg.norm(self._target[0] - target)) <= tol,
                            'placing the target', sim_timeout_s=1.0)
            if ok:
                with self._cv:
                    return self._target[1]
            if time.monotonic() - begun > self.cfg.service_timeout_s:
                raise GraphError(f'sim/target never reached {target.tolist()} '
                                 '(does the simulator subscribe sim/set_target?)')

    def reach(self, target: np.ndarray) -> ReachOutcome:
        self._await_answer(np.asarray(target, dtype=np.float64))
        return self._scored(self._settled_outcome())

    def _scored(self, out: ReachOutcome) -> ReachOutcome:
        """With ground truth: log the true hand of this reach under the current phase."""
        if self._truth is not None:
            self._truth.record(self._phase, self._shown, self._true_hand())
        return out

    def reach_corrected(self, target: np.ndarray) -> ReachOutcome:
        """Place the target with the corrected reach off (the map answers it with V_s), then
        switch it on: the map begins a corrected reach of this target at its next frame, and
        the first reach report after that is this target's, bounded in sim time; score where
        the arm settles. With the reach left on, a target equal to the one before (one
        target, both stages) was 'the same target' of the reach begun for the basic stage's
        last frame, before the placement: no new reach, no report it could match, 30 s of
        waiting (demo.sh --hardware --emulate, 1 target)."""
        self.set_corrected(False)
        self._await_answer(np.asarray(target, dtype=np.float64))
        with self._cv:
            first = len(self._reach_reports)
        self.set_corrected(True)
        done = self._wait(lambda: len(self._reach_reports) > first,
                          f'the corrected reach ({names.SOFM_REACH})',
                          sim_timeout_s=self.cfg.corrected_timeout_s, watch=('motor',))
        if not done:
            self._notes.append(f'corrected reach of {target.tolist()}: no report in '
                               f'{self.cfg.corrected_timeout_s:g} s sim; scored where the arm was')
        return self._scored(self._settled_outcome())

    def _await_answer(self, target: np.ndarray) -> int:
        """Place the target, then wait until the map has answered a frame that shows it;
        returns when (sim time) the target was in place."""
        placed_ns = self._place_target(target)
        cams = self._cameras
        # The map answers the target it sees: wait for a frame showing the target where it
        # now is in every camera, then for a command issued after that frame.

        def shown() -> bool:
            return all(self._target_px_ns.get(c, -1) >= placed_ns for c in cams)

        def hidden(since_ns: int) -> bool:
            # A camera whose detector has found the hand in UNSEEN_AFTER_FRAMES frames since
            # `since_ns`, and the target in none of them, does not see the target: no need to
            # sit out reach_timeout_s of simulated time, twice (the SoftArm's arm often hides
            # the target from one of its cameras). Virtual targets (hardware) are not in the
            # frames: they wait as before.
            if self._by_cameras:
                return False
            return any(self._target_px_ns.get(c, -1) < placed_ns and sum(
                1 for stamp, views in self._hand_px_at.items()
                if stamp >= since_ns and c in views) >= UNSEEN_AFTER_FRAMES for c in cams)

        self._wait(lambda: shown() or hidden(placed_ns),
                   'seeing the placed target (camera/*/target_px)',
                   sim_timeout_s=self.cfg.reach_timeout_s)
        seen = shown()
        if not seen and not self._by_cameras:
            # The arm, where the last reach left it, may hide the target from a camera (the
            # map answers only a target every camera sees): out of the way, and look again.
            self._motor_pub.publish(motor_to_msg(self._home_command()))
            self._await_settled('moving out of the cameras\' view')
            with self._cv:
                moved_ns = self._now_ns
            self._wait(lambda: shown() or hidden(moved_ns),
                       'seeing the placed target with the arm out of the way',
                       sim_timeout_s=self.cfg.reach_timeout_s)
            seen = shown()
            self._notes.append(f'target {target.tolist()} not seen by every camera with the '
                               'arm where it was; moved to mid-range: '
                               + ('seen then' if seen else 'still not seen'))
        elif not seen:
            self._notes.append(f'target {target.tolist()} not seen by every camera in time')
        # The map's answer to a frame that shows it (stamped: motor_command is not, and an
        # answer to an older frame may still be in flight after the target frame came).
        self._wait(lambda: self._answered_ns >= placed_ns, 'the map answering the target',
                   sim_timeout_s=self.cfg.reach_timeout_s, watch=('motor',))
        return placed_ns

    def practice(self, target: np.ndarray) -> PracticeReport:
        """Place the target and follow the corrector's reports of the task
        (`cerebellar_corrector/practice`): started, then one per iteration (the ground-truth
        hand when each came is the learning curve), then the outcome; score once the arm has
        settled."""
        target = np.asarray(target, dtype=np.float64)
        # The target is placed with the stage off and the map's answer to it awaited, so
        # that when the stage comes on, the V_s starting the task surely answers this target
        # (an answer to an older frame still in flight would start it from elsewhere).
        self.set_cerebellar(False)
        self._await_answer(target)
        with self._cv:
            first = len(self._practice)
        self.set_cerebellar(True)
        task: list[int] = []      # the corrector's number of the newest task started since

        def outcome() -> PracticeEvent | None:
            # The newest task: a report of a task begun before the stage was switched off
            # may still arrive after `first` (reliable, in order); that task was dropped
            # without an outcome, and the one begun for this target follows it.
            events = [e for e, _ in self._practice[first:]]
            started = [e.task for e in events if e.kind == 'started']
            if not started:
                return None
            task[:] = started[-1:]
            return next((e for e in events if e.kind == 'outcome' and e.task == task[0]), None)

        # The timeout is on silence: every report shows the corrector is practising.
        result: PracticeEvent | None = None
        while True:
            with self._cv:
                heard = len(self._practice)
            if self._wait(lambda: outcome() is not None or len(self._practice) > heard,
                          f'practice ({names.CEREBELLAR_PRACTICE})',
                          sim_timeout_s=self.cfg.practice_timeout_s, watch=('final',)):
                with self._cv:
                    result = outcome()
                if result is not None:
                    break
            else:
                break
        with self._cv:
            reports = [(e, hand) for e, hand in self._practice[first:]
                       if task and e.task == task[0]]
        curve = [(e.iteration, distance_m(hand, target)) for e, hand in reports
                 if e.kind == 'iteration' and hand is not None]
        if result is None:
            self._notes.append(f'practice of target {target.tolist()}: the corrector fell '
                               f'silent for {self.cfg.practice_timeout_s:g} s sim without an '
                               'outcome; scored where the arm was')
        iterations = result.iteration if result is not None else (curve[-1][0] if curve else 0)
        out = self._scored(self._settled_outcome())
        return PracticeReport(out.hand, out.target, iterations,
                              result is not None and result.reached, curve,
                              None if result is None else result.delta_hat)

    def _await_settled(self, what: str) -> tuple[bool, int]:
        """Until the arm has settled (reach_timeout_s): (settled, message time then)."""
        with self._cv:
            self._settle = SettleDetector(self.cfg.settle_velocity,
                                          int(self.cfg.settle_hold_s * 1e9))
            self._settle.arm(self._now_ns)
            self._settled = False
        sub = self._subscribe(JointState, names.JOINT_STATES, self._on_joint_states)
        try:
            settled = self._wait(lambda: self._settled, what,
                                 sim_timeout_s=self.cfg.reach_timeout_s)
        finally:
            self._unsubscribe(sub)
        with self._cv:
            self._settle = None
            return settled, self._now_ns

    def _settled_outcome(self) -> ReachOutcome:
        settled, settled_ns = self._await_settled('settling')
        if self._by_cameras:
            # the hand the cameras triangulate after the arm came to rest (not in flight)
            if not self._wait(lambda: self._hand is not None and self._hand[1] >= settled_ns,
                              'the cameras seeing the hand at rest (visual/hand)',
                              sim_timeout_s=self.cfg.reach_timeout_s):
                self._notes.append('a reach was scored with the last hand the cameras saw '
                                   '(not seen at rest)')
        with self._cv:
            return ReachOutcome(self._hand[0].copy(), self._target[0].copy(), settled)

    def _collect_virtual_targets(self, n: int) -> list[VirtualTarget]:
        """Execute held-out random commands; each settled hand both cameras see is a target."""
        from softarm_control.experiment.scoring import seed_streams
        self._wait(lambda: self._n_joints > 0, 'waiting for joint_states')
        commands = held_out_commands(seed_streams(self.cfg.seed)['targets'], self._n_joints)
        out: list[VirtualTarget] = []
        tries = 0
        bar = Progress(n, 'virtual targets')
        while len(out) < n:
            tries += 1
            if tries > 5 * n:
                raise GraphError(f'only {len(out)} of {n} held-out commands put the hand where '
                                 'every camera sees it')
            u = next(commands)
            self._motor_pub.publish(motor_to_msg(u))
            _, t = self._await_settled('settling at a held-out command')
            cams = self._cameras
            seen = self._wait(lambda: self._hand is not None and self._hand[1] >= t and
                              all(self._hand_px_ns.get(c, -1) >= t for c in cams),
                              'the cameras seeing the hand at a held-out command', sim_timeout_s=2.0)
            if not seen:
                continue
            with self._cv:
                target = VirtualTarget(u, {c: self._hand_px[c].copy() for c in cams},
                                       self._hand[0].copy())
            target.truth = self._true_hand()
            out.append(target)
            bar.update(len(out))
        bar.close()
        return out

    # --- the procedure -----------------------------------------------------------------------

    def _discover_cameras(self) -> list[str]:
        """Cameras whose target_px the detector publishes (the graph, not a config copy).
        Discovery comes topic by topic: the first seen was once one camera of two (the
        practice then looked for the target in the left camera alone). So it waits until it
        sees every camera of the map's order, or, without one, a set unchanged for a second;
        at the deadline, it goes on with what it sees and says which are missing."""
        expected = set(self._map_cameras() or [])
        deadline = time.monotonic() + self.cfg.service_timeout_s
        seen: list[str] = []
        since = time.monotonic()
        while time.monotonic() < deadline:
            cams = sorted({t.split('/')[2] for t, _ in self.get_topic_names_and_types()
                           if t.startswith('/camera/') and t.endswith('/target_px')})
            if cams and expected <= set(cams):
                return cams
            if cams != seen:
                seen, since = cams, time.monotonic()
            elif cams and not expected and time.monotonic() - since >= 1.0:
                return cams
            time.sleep(0.2)
        if seen:
            self.get_logger().warning(
                f'cameras {sorted(expected - set(seen))} of the map publish no target_px '
                f'after {self.cfg.service_timeout_s:g} s: going on with {seen}')
            return seen
        raise GraphError('no camera/<cam>/target_px topic: is target_detector running?')

    def _map_cameras(self) -> list[str] | None:
        """The order of cameras in the map's r: the one the arm's parameter file gives the
        controller (the map file does not record camera names)."""
        from softarm_control.params.sofm_controller import load_controller_config
        from softarm_core.config import ConfigError
        try:
            return list(load_controller_config(self.cfg.arm).cameras)
        except (ConfigError, FileNotFoundError, ImportError) as exc:
            # Only the lattice plot needs it: never lose a finished experiment over it.
            self.get_logger().warning(f'camera order of the map unknown ({exc}); using sorted')
            return None

    def _main(self) -> None:
        try:
            self.exit_code = self._experiment()
        except Stopped:
            self._write_so_far('stopped (SIGINT/SIGTERM: the launch script stops the graph '
                               'when a node dies or on Ctrl-C)')
            self.exit_code = 130
        except (GraphError, ValueError, RuntimeError) as exc:
            self.get_logger().error(f'experiment failed: {exc}')
            self._write_so_far(f'failed: {exc}')
            self.exit_code = 1
        except Exception:  # noqa: BLE001 - report, then end the process
            self.get_logger().error('experiment failed:\n' + traceback.format_exc())
            self._write_so_far('failed: internal error (see the experiment log)')
            self.exit_code = 1
        finally:
            self.finished.set()         # `run` ends the spin loop and cleans up

    def _resume_point(self, targets: np.ndarray) -> BabbleResume | None:
        """Where the interrupted run in run_dir continues: the babbling steps in the map file
        sofm_controller autosaved (and resumed from), the rest from the run's checkpoint."""
        from softarm_control.learning.babbling import BabbleSession
        from softarm_control.learning.sofm import SensoryMotorMap
        cfg, log = self.cfg, self.get_logger()
        steps_done = 0
        if cfg.map_file and Path(cfg.map_file).is_file():
            smap = SensoryMotorMap.load(cfg.map_file, arm=cfg.arm)
            steps_done = BabbleSession.from_map(smap, 0).counts.steps
        resume = BabbleResume.load(cfg, targets, steps_done)
        if resume is None:
            log.warning(f'resume: no checkpoint in {cfg.run_dir} (the run stopped before '
                        'babbling): starting from the beginning')
        return resume

    def _experiment(self) -> int:
        from softarm_control.experiment.plots import write_plots
        from softarm_control.experiment.scoring import make_test_targets, seed_streams
        from softarm_sim.arms import load_arm_config, make_arm

        cfg = self.cfg
        log = self.get_logger()
        self._cameras = self._discover_cameras()
        with self._cv:
            self._heard['pixels'] = time.monotonic()
        self._subscribe_pixels()
        self._wait(lambda: self._hand is not None,
                   'waiting for ' + ('visual/hand' if self._by_cameras else 'sim/hand'))
        log.info(f'cameras {self._cameras}; making {cfg.targets} test targets (seed {cfg.seed})')
        scratch = make_arm(cfg.arm, load_arm_config(cfg.arm))
        try:
            if self._by_cameras:
                targets = self._virtual_targets()
            else:
                targets = make_test_targets(scratch, cfg.targets, seed_streams(cfg.seed)['targets'])
            cameras = {c: scratch.camera(c) for c in self._cameras}   # for the plots only
        finally:
            getattr(scratch, 'close', lambda: None)()
        previous = ExperimentResults.read(cfg.run_dir) if cfg.stage == 'practice' else None
        resume = self._resume_point(targets) if cfg.resume and cfg.stage != 'practice' else None
        def say(text: str) -> None:
            if text.startswith('phase '):
                self._phase = text.split()[1]    # the stage the ground truth is logged under
            log.info(text)

        results = run_experiment(cfg, self, targets, time.monotonic, say, previous,
                                 resume=resume, checkpoint_dir=cfg.run_dir,
                                 checkpoint=self._checkpoint)
        results.notes += self._notes
        if self._by_cameras:
            results.scored_by = SCORED_BY['cameras']
            if self._truth is not None:
                results.ground_truth = self._truth_results(previous)
        with self._cv:
            hand_px = {c: np.array(v).reshape(-1, 2) for c, v in self.babble_hand_px.items()}
        paths = list(results.write(cfg.run_dir).values())
        paths += write_plots(results, Path(cfg.run_dir), cameras, map_file=cfg.map_file or None,
                             map_cameras=self._map_cameras(), babble_hand_px=hand_px,
                             lattice=cfg.stage != 'practice',   # drawn after babbling
                             warn=log.warning)
        print(results.text_table(), flush=True)
        if results.workspace_extent_px is not None:
            log.info(f'workspace extent in the cameras: {results.workspace_extent_px:.1f} px')
        log.info('wrote ' + ', '.join(str(p) for p in paths))
        return 0

    def _virtual_targets(self) -> np.ndarray:
        """cameras scoring: collect the virtual targets (stage map, all), or load the ones
        stage map collected (stage practice); (n, 3) their triangulated points."""
        cfg = self.cfg
        path = Path(cfg.run_dir) / VIRTUAL_TARGETS
        if cfg.truth_scene_file:
            import mujoco

            from softarm_sim.arms import model_path
            self._truth_model = mujoco.MjModel.from_xml_path(str(model_path(cfg.arm)))
        with self._cv:   # the map answers no target while held-out commands are executed
            self._shown = None
        self._in_executor(lambda: self._target_px_pubs.update({
            c: health(self).publisher(PointStamped, names.pixel_point(c, 'target'),
                                     qos_profile(qos.STATE)) for c in self._cameras}))
        if cfg.stage == 'practice' or cfg.resume:
            self._virtual = load_virtual_targets(path)
        else:
            self.set_cerebellar(False)        # the corrector passes the commands through
            self._virtual = self._collect_virtual_targets(cfg.targets)
            save_virtual_targets(path, self._virtual)
        if cfg.truth_scene_file:
            self._truth = TruthLog([t.truth for t in self._virtual])
        return np.array([t.point for t in self._virtual])

    def _truth_results(self, previous: ExperimentResults | None) -> dict:
        """The ground truth beside the camera scores (stage practice: merged with stage map's)."""
        truth = self._truth
        errors = truth.stage_errors_m()
        before = (previous.ground_truth or {}) if previous is not None else {}
        extent = before.get('workspace_extent_m') or truth.workspace.extent_m
        for stage, vals in before.get('errors_m', {}).items():
            if all(v is None for v in errors[stage]):
                errors[stage] = vals
        return {**truth_summary(errors, extent), 'errors_m': errors,
                'targets_true_m': [None if t is None else t.tolist() for t in truth.targets]}

    def _checkpoint(self, results: ExperimentResults) -> None:
        """The results so far on disk (complete False): a run that dies keeps them."""
        self._results = results
        results.write(self.cfg.run_dir)

    def _write_so_far(self, how: str) -> None:
        results = self._results
        if results is None or results.complete:
            return
        results.notes.append(f'run {how}')
        try:
            paths = results.write(self.cfg.run_dir)
        except OSError as exc:
            self.get_logger().error(f'could not write the results so far: {exc}')
            return
        self.get_logger().warning(f'results so far (incomplete) in {paths["json"]}')

    def close(self) -> None:
        self._stop.set()
        self._worker.join(timeout=5.0)


def main(args: list[str] | None = None) -> int:
    holder: list[ExperimentNode] = []

    def make() -> ExperimentNode:
        node = ExperimentNode()
        holder.append(node)
        return node

    code = run(make, args, name=NODE_NAME)
    if code == 0 and holder:
        code = holder[0].exit_code
    return code


if __name__ == '__main__':
    sys.exit(main())
