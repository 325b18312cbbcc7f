"""Runs a simulated arm at a pace: a physics thread and a render thread (no rclpy).

The physics thread steps the arm one state period at a time (e.g. 4 ms of simulated time)
and hands states to `on_state` and snapshots to the render thread, which renders every
camera with its own GL context and hands the frames to `on_frames`, stamped with the
snapshot's time (always the stamp of a state handed to `on_state` just before).

Two paces:
- `speed_factor` > 0 (hardware-like): simulated time is held at speed_factor x wall time.
  Frames are due at `camera_rate_hz` of simulated time; a render thread that falls behind
  drops older snapshots (counted), so rendering never stalls physics, as a real camera's
  frames would be lost. States above real time are decimated (every ceil(speed_factor)-th).
- `speed_factor` = 0 (as fast as the compute allows): lock-step. At each frame the physics
  waits until the frames are rendered and handed to `on_frames` (published), so a frame is
  never behind the state it shows, and simulated time advances only as fast as the frames
  are made. States go to `on_state` at most `state_rate_hz` per wall second (and with every
  frame): their rate does not scale with the speed-up.

Captures (`request_capture`, the simulated camera's hardware trigger wired to the arm's
"in position" signal): the frames of the first state at rest after the next command
(`command`) has moved the arm (every joint slower than the arm's `settle_velocity` for
`settle_hold_s`, actuators at their commands), or of the state `settle_timeout_s` after that
command. A consumer requests first, then commands: a capture never shows the posture before
its command (a command that overtook its request leaves the capture waiting, and the
consumer times out, never learns from a wrong picture). The state of a capture is
always handed to `on_state`, then its stamp to `on_capture` (the camera's "exposure done"
signal: a consumer may command the next movement while the frames render and travel), then
the frames to `on_frames`. Captures are rendered in lock-step at either pace (never
dropped). A request puts the cameras in trigger mode, as an industrial camera's: no
periodic frame while a capture is pending nor until `trigger_hold_s` of wall time after the
last request, so every frame a triggering consumer gets after its request is its capture.
Lock-step, nothing is rendered during a movement then: the physics runs through it, and
states go out only with the captures and at most `trigger_state_rate_hz` per wall second
(the consumers of the trigger need the rest, not the way there; /clock stays alive), and
/clock at most `trigger_state_rate_hz` per wall second as well: a capture's state has
`clock` False unless one is due (its consumers pair it by its stamp; the nodes' clocks
may lag it by up to that period); while
no commanded capture is pending (the consumer deciding, a command in flight) it runs in
real time.

Settle skips (`skip_settle`, lock-step only, for a consumer that uses no frame of a settling
arm, as the practice's rests do): from the next command until the arm is at rest by the same criterion
(without requiring motion: a small correction may never reach the settle velocity) or
`settle_timeout_s` after it, no periodic frames; then periodic frames again, the first of the
state at rest, handed to `on_state` after the state where that rest began (the consumer's own
rest detection sees the whole hold). Lock-step, the physics runs through the settle as fast as it can, and frames
pace it again from the rest on, so it never runs on far past the rest its consumer waits for.
The criterion is `softarm_core.settle.SettleWait`, which the in-process stand-in runs too.

Idle (lock-step): an arm at rest (`MujocoArm.is_still`) for `idle_after_s` of simulated time
with no new command since (`command(..., changed=False)` is a hold: the same command again)
and no wait pending shows the same picture frame after frame; rendering those flat out kept a
core busy while every consumer was busy elsewhere (nodes starting, the experiment between
stages). Then it runs in real time, frames at the camera rate and states (so /clock) at
`idle_state_rate_hz` of simulated time (10 Hz, with the frames), not at the state rate: the
same state again, which every node with use_sim_time handled at 250 Hz (the graph section
of `softarm bench` prints every node's CPU share idle). A new command, or the arm moving, and
it runs as fast as it can again. `idle_after_s` (5 s) is longer than any wait
of a consumer for a rest of its own (settle timeouts of 3 s): the practice's rest detection
reads noisy encoders and may wait out its timeout on an arm the physics calls still, and
those waits must not go at real time (with idle after 1 s, one SoftArm demo, killed before
its end, had practice iterations of 3 s on two targets; the idle pace was not confirmed as
the cause: bench/results/idle-2026-12-21/README.md).

Commands, target placement and resets go through `with_arm`, which runs a function on the
arm under the lock the physics thread steps under. Stamps stay monotonic across resets.
Nothing here ever waits for a consumer of the states or frames (only for the render
thread), so a consumer that waits for simulated time cannot deadlock it.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TypeVar

import numpy as np

from softarm_core.arm_api import CameraModel
from softarm_core.settle import SettleWait
from softarm_sim.arms import MujocoArm
from softarm_sim.cameras import SceneRenderer, Snapshot

T = TypeVar('T')

#: lock-step: states between two looks at whether the arm is still, for idling (25 states of
#: 4 ms: every 0.1 s of simulated time, against an idle_after_s of seconds)
IDLE_CHECK_EVERY = 25


@dataclass(frozen=True)
class ArmState:
    """One published state: encoder angles, velocities, efforts (m,), ground-truth markers.
    `clock`: whether this state also advances /clock (see the module docstring)."""

    stamp_ns: int
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    markers: dict[str, np.ndarray]
    clock: bool = True


@dataclass
class RunnerStats:
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    states: int = 0            # states handed to on_state
    states_skipped: int = 0    # computed but not handed on (rate bounded in wall time)
    frames: int = 0            # snapshots rendered (all cameras)
    frames_dropped: int = 0    # snapshots replaced before the render thread took them
    captures: int = 0          # requested captures rendered
    capture_timeouts: int = 0  # of those, taken at settle_timeout_s, not at rest
    settle_skips: int = 0      # settle skips requested (no frames while the arm settled)
    settle_timeouts: int = 0   # of those, ended at settle_timeout_s, not at rest
    physics_s: float = 0.0     # wall time spent stepping the physics
    render_s: float = 0.0      # wall time spent rendering
    lag_resets: int = 0        # times the pacer gave up catching up (more than 0.5 s behind)
    idle_periods: int = 0      # lock-step: times it went to real time, idle (see the module)

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else 0.0

    @property
    def state_rate_hz(self) -> float:
        return self.states / self.wall_time_s if self.wall_time_s > 0 else 0.0

    def ms_per_camera_frame(self, n_cameras: int) -> float:
        return 1e3 * self.render_s / max(1, self.frames * n_cameras)


class SimRunner:
    """Physics and rendering threads around one arm; see the module docstring."""

    def __init__(self, arm: MujocoArm, *, speed_factor: float = 1.0,
                 state_rate_hz: float = 200.0, camera_rate_hz: float = 10.0,
                 publish_cameras: bool = True, trigger_hold_s: float = 1.0,
                 trigger_state_rate_hz: float = 10.0, idle_after_s: float = 5.0,
                 idle_state_rate_hz: float = 10.0,
                 on_state: Callable[[ArmState], None] | None = None,
                 on_frames: Callable[[int, dict[str, np.ndarray]], None] | None = None,
                 on_capture: Callable[[int], None] | None = None) -> None:
        if speed_factor < 0:
            raise ValueError(f'speed_factor {speed_factor} must be >= 0')
        if min(state_rate_hz, camera_rate_hz, trigger_state_rate_hz, idle_state_rate_hz) <= 0:
            raise ValueError('state_rate_hz, camera_rate_hz, trigger_state_rate_hz and '
                             'idle_state_rate_hz must be > 0')
        if not idle_after_s > 0:
            raise ValueError(f'idle_after_s {idle_after_s} must be > 0')
        self._idle_after_ns = int(idle_after_s * 1e9)
        self._woken_ns = 0        # stamp of the last new command (idle counts from then on)
        self.idle = False         # lock-step, at rest and idle: running in real time
        self.pace = speed_factor  # the pace in effect: simulated / wall time, 0 flat out
        self.arm = arm
        self.speed_factor = speed_factor
        self.lockstep = speed_factor == 0
        dt = arm.model.opt.timestep
        self.steps_per_state = max(1, int(round(1.0 / (state_rate_hz * dt))))
        self.camera_period_ns = int(round(1e9 / camera_rate_hz))
        self.publish_cameras = publish_cameras and len(arm.camera_names) > 0
        # above real time, states are thinned so their wall rate stays at most state_rate_hz
        self._state_wall_period_s = 1.0 / state_rate_hz
        self._trigger_state_wall_period_s = 1.0 / trigger_state_rate_hz
        # idle (real time), states in simulated time: the same state again, and every node
        # with use_sim_time pays rclpy's handling of each /clock
        self._idle_state_period_ns = int(round(1e9 / idle_state_rate_hz))
        self._every_nth_state = 1 if self.lockstep else max(1, math.ceil(speed_factor))
        self.on_state = on_state or (lambda state: None)
        self.on_frames = on_frames or (lambda stamp, frames: None)
        self.on_capture = on_capture or (lambda stamp: None)
        self.stats = RunnerStats()
        self._lock = threading.Lock()
        self._offset_ns = 0
        self._capture: SettleWait | None = None
        self.trigger_hold_s = trigger_hold_s
        self._last_request_wall = -math.inf
        self._resume = False      # the pending wait is a settle skip (not a capture)
        self._still_state: ArmState | None = None   # where the pending wait's rest began
        self._emitted_ns = -1     # stamp of the newest state handed to on_state
        self._stop = threading.Event()
        self._snapshots: queue.Queue[tuple[Snapshot, threading.Event | None]] = \
            queue.Queue(maxsize=1)
        self._threads: list[threading.Thread] = []
        self._error: BaseException | None = None

    # --- control -----------------------------------------------------------------------

    @property
    def stamp_ns(self) -> int:
        """Simulated time of the last step, monotonic across resets, ns."""
        return self._offset_ns + self.arm.time_ns

    def with_arm(self, fn: Callable[[MujocoArm], T]) -> T:
        """Run fn(arm) between physics steps."""
        with self._lock:
            return fn(self.arm)

    def command(self, fn: Callable[[MujocoArm], T], changed: bool = True) -> T:
        """Run fn(arm) (a command) between physics steps; a pending capture waits for the
        rest after the first command since its request. `changed` False: the same command
        as the one before (a drive's hold), which does not end idling."""
        with self._lock:
            result = fn(self.arm)
            if changed:
                self._woken_ns, self.idle = self.stamp_ns, False
            if self._capture is not None:
                self._capture.commanded(self.stamp_ns)
            return result

    def reset(self, seed: int | None = None) -> None:
        with self._lock:
            self._offset_ns += self.arm.time_ns
            self.arm.reset(seed)
            self._woken_ns = self.stamp_ns

    def request_capture(self) -> bool:
        """Frames of the next state at rest (see the module docstring). False if cameras
        are off (nothing will come); a request while one is pending replaces it."""
        if not self.publish_cameras:
            return False
        with self._lock:
            self._capture = SettleWait(requested_ns=self.stamp_ns)
            self._last_request_wall = time.monotonic()
            self._resume = False
        return True

    def skip_settle(self) -> bool:
        """No periodic frames from the next command until the arm is at rest (or
        settle_timeout_s after that command); then periodic frames again, the first of the
        state at rest. Lock-step, the physics runs through the settle as fast as it can. For
        a consumer that has no use for the frames of a settling arm (the practice's rests).
        Lock-step only, where it buys speed: at a hardware-like pace the cameras free-run as
        a real camera does (which ignores it too). False if ignored (that, or cameras off);
        replaces a pending capture."""
        if not self.publish_cameras or not self.lockstep:
            return False
        with self._lock:
            self._capture = SettleWait(requested_ns=self.stamp_ns, require_motion=False)
            self._resume = True
            self.stats.settle_skips += 1
        return True

    def start(self) -> None:
        self._stop.clear()
        self._threads = [threading.Thread(target=self._guard(self._physics), name='physics',
                                          daemon=True)]
        if self.publish_cameras:
            self._threads.append(threading.Thread(target=self._guard(self._render), name='render',
                                                  daemon=True))
        for t in self._threads:
            t.start()

    def stop(self, timeout: float = 5.0) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout)
        self._threads = []

    @property
    def error(self) -> BaseException | None:
        """The exception that ended a thread, if one did."""
        return self._error

    def alive(self) -> bool:
        return bool(self._threads) and all(t.is_alive() for t in self._threads)

    # --- threads -----------------------------------------------------------------------

    def _guard(self, fn: Callable[[], None]) -> Callable[[], None]:
        def run() -> None:
            try:
                fn()
            except BaseException as exc:  # noqa: BLE001 - reported through `error`
                self._error = exc
                self._stop.set()
        return run

    def _physics(self) -> None:
        arm, stats, cfg = self.arm, self.stats, self.arm.config
        hold_ns, timeout_ns = int(cfg.settle_hold_s * 1e9), int(cfg.settle_timeout_s * 1e9)
        first_wall = wall0 = last_state_wall = last_clock_wall = time.monotonic()
        last_speed = self.speed_factor
        sim_start = sim0 = self.stamp_ns          # (wall0, sim0): the pacing anchor
        next_frame_ns = sim0
        next_idle_state_ns = 0              # idle: the next state due (simulated time)
        still_since: int | None = None      # lock-step: stamp the arm has been still since
        n = 0
        while not self._stop.is_set():
            snapshot, captured, capture_taken = None, False, False
            with self._lock:
                t0 = time.monotonic()
                arm.step(self.steps_per_state)
                stats.physics_s += time.monotonic() - t0
                stamp = self.stamp_ns
                # A state is built only to be handed on or kept (lock-step through a
                # movement, most are neither: hundreds per capture).
                state: ArmState | None = None
                capture, rest_began = self._capture, None
                # The settle criterion's sample, taken once: at every state for a pending
                # wait, every IDLE_CHECK_EVERY-th for idling (one per state was 9 % of the
                # SoftArm simulator's time while babbling, py-spy)
                still = arm.is_still() if capture is not None or \
                    (self.lockstep and n % IDLE_CHECK_EVERY == 0) else None
                if capture is not None:
                    ready = capture.ready(stamp, still, hold_ns, timeout_ns)
                    if capture.still_since_ns == stamp:
                        self._still_state = state = self._state_now(stamp)
                    if ready is not False:
                        self._capture, captured = None, True
                        if self._resume:   # periodic frames from here, this one the first
                            next_frame_ns = stamp + self.camera_period_ns
                            stats.settle_timeouts += ready is None
                            # the state the rest began at goes out with the rest's end:
                            # the consumer's own rest detection sees the whole hold
                            rest_began = self._still_state if ready else None
                        else:
                            capture_taken = True
                            stats.captures += 1
                            stats.capture_timeouts += ready is None
                triggered = capture is not None or \
                    t0 - self._last_request_wall < self.trigger_hold_s
                if self.lockstep and still is not None:
                    still_since = (still_since if still_since is not None else stamp) \
                        if still else None
                    idle = capture is None and still_since is not None and \
                        stamp - max(still_since, self._woken_ns) >= self._idle_after_ns
                    stats.idle_periods += idle and not self.idle
                    self.idle = idle
                if captured or (self.publish_cameras and stamp >= next_frame_ns
                                and not triggered):
                    snapshot = Snapshot.of(arm.data, stamp)
                    if not captured:
                        next_frame_ns = max(next_frame_ns + self.camera_period_ns, stamp)
                n += 1
                now = time.monotonic()
                if self.lockstep and self.idle:
                    due = stamp >= next_idle_state_ns
                elif self.lockstep:
                    period = self._trigger_state_wall_period_s if triggered \
                        else self._state_wall_period_s
                    due = now - last_state_wall >= period
                else:
                    due = n % self._every_nth_state == 0
                if state is None and (due or snapshot is not None):
                    state = self._state_now(stamp)
            if rest_began is not None and rest_began.stamp_ns > self._emitted_ns:
                self._emit_state(rest_began)
            if state is not None and (due or snapshot is not None):
                if self.lockstep and triggered:
                    # /clock at most trigger_state_rate_hz a wall second here too: a capture's
                    # state (one per babbling step, 50 a second planar) without it: every node
                    # with use_sim_time pays rclpy's handling of each /clock
                    if now - last_clock_wall >= self._trigger_state_wall_period_s:
                        last_clock_wall = now
                    else:
                        state = replace(state, clock=False)
                self._emit_state(state)
                last_state_wall = now
                next_idle_state_ns = stamp + self._idle_state_period_ns
            else:
                stats.states_skipped += 1
            if snapshot is not None:
                if capture_taken:
                    # the capture is taken (its state handed on): the consumer may command
                    # the next movement while these frames render
                    self.on_capture(stamp)
                if self.lockstep or captured:
                    self._render_and_wait(snapshot)
                else:
                    self._offer(snapshot)
            now = time.monotonic()
            stats.sim_time_s = (stamp - sim_start) / 1e9
            stats.wall_time_s = now - first_wall
            # Lock-step in trigger mode, unless a commanded movement is to be captured, nobody
            # waits for anything the physics could make: real time, not a spinning core. Idle
            # (still, no new command): the same.
            moving = capture is not None and not captured and capture.commanded_ns is not None
            speed = self.speed_factor or \
                (1.0 if (triggered and not moving) or self.idle else 0.0)
            if speed != last_speed:
                wall0, sim0, last_speed = now, stamp, speed
            self.pace = speed
            if speed > 0:
                ahead = wall0 + (stamp - sim0) / 1e9 / speed - now
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -0.5:  # far behind: re-anchor instead of bursting to catch up
                    stats.lag_resets += 1
                    wall0, sim0 = now, stamp

    def _state_now(self, stamp: int) -> ArmState:
        """The arm's state now (under the lock), stamped `stamp`."""
        arm = self.arm
        return ArmState(stamp, arm.joint_angles(), arm.joint_velocities(), arm.joint_efforts(),
                        arm.marker_positions())

    def _emit_state(self, state: ArmState) -> None:
        self.on_state(state)
        self._emitted_ns = state.stamp_ns
        self.stats.states += 1

    def _offer(self, snapshot: Snapshot, done: threading.Event | None = None) -> None:
        """Hand a snapshot to the render thread, replacing one it has not taken yet."""
        try:
            self._snapshots.put_nowait((snapshot, done))
        except queue.Full:
            try:
                _old, old_done = self._snapshots.get_nowait()
                self.stats.frames_dropped += 1
                if old_done is not None:   # cannot happen: whoever offered it is waiting
                    old_done.set()
            except queue.Empty:
                pass
            self._snapshots.put_nowait((snapshot, done))

    def _render_and_wait(self, snapshot: Snapshot) -> None:
        """Lock-step: return once the frames of `snapshot` went to on_frames (or on stop)."""
        done = threading.Event()
        self._offer(snapshot, done)
        while not done.wait(0.1):
            if self._stop.is_set():
                return

    def _render(self) -> None:
        renderer = SceneRenderer(self.arm.model)
        cfg = self.arm.config
        try:
            while not self._stop.is_set():
                try:
                    snapshot, done = self._snapshots.get(timeout=0.1)
                except queue.Empty:
                    continue
                try:
                    t0 = time.monotonic()
                    frames = {cam: renderer.render(snapshot, cam, cfg.camera_width,
                                                   cfg.camera_height)
                              for cam in self.arm.camera_names}
                    self.stats.render_s += time.monotonic() - t0
                    self.stats.frames += 1
                    self.on_frames(snapshot.time_ns, frames)
                finally:
                    if done is not None:
                        done.set()
        finally:
            renderer.close()

    def camera_models(self) -> dict[str, CameraModel]:
        return self.with_arm(lambda arm: {c: arm.camera(c) for c in arm.camera_names})
