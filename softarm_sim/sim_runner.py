"""Runs a simulated arm in (scaled) real time: a physics thread and a render thread (no rclpy).

The physics thread steps the arm one state period at a time (e.g. 5 ms of simulated time),
hands every state to `on_state` and, at the camera rate, a snapshot of the state to the
render thread, then sleeps to keep simulated time at `speed_factor` x wall time
(0 = as fast as possible). The render thread renders every camera of the newest snapshot
with its own GL context and hands the frames to `on_frames`, stamped with the snapshot's
time; when it falls behind, older snapshots are dropped (counted), so rendering never
stalls physics or the state stream.

Commands, target placement and resets go through `with_arm`, which runs a function on the
arm under the lock the physics thread steps under. Stamps stay monotonic across resets.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from softarm_core.arm_api import CameraModel
from softarm_sim.arms import MujocoArm
from softarm_sim.cameras import SceneRenderer, Snapshot

T = TypeVar('T')


@dataclass(frozen=True)
class ArmState:
    """One published state: encoder angles, velocities, efforts (m,), ground-truth markers."""

    stamp_ns: int
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    markers: dict[str, np.ndarray]


@dataclass
class RunnerStats:
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    states: int = 0
    frames: int = 0            # snapshots rendered (all cameras)
    frames_dropped: int = 0    # snapshots replaced before the render thread took them
    render_s: float = 0.0      # wall time spent rendering
    lag_resets: int = 0        # times the pacer gave up catching up (more than 0.5 s behind)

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
                 publish_cameras: bool = True,
                 on_state: Callable[[ArmState], None] | None = None,
                 on_frames: Callable[[int, dict[str, np.ndarray]], None] | None = None) -> None:
        if speed_factor < 0:
            raise ValueError(f'speed_factor {speed_factor} must be >= 0')
        if state_rate_hz <= 0 or camera_rate_hz <= 0:
            raise ValueError('state_rate_hz and camera_rate_hz must be > 0')
        self.arm = arm
        self.speed_factor = speed_factor
        dt = arm.model.opt.timestep
        self.steps_per_state = max(1, int(round(1.0 / (state_rate_hz * dt))))
        self.camera_period_ns = int(round(1e9 / camera_rate_hz))
        self.publish_cameras = publish_cameras and len(arm.camera_names) > 0
        self.on_state = on_state or (lambda state: None)
        self.on_frames = on_frames or (lambda stamp, frames: None)
        self.stats = RunnerStats()
        self._lock = threading.Lock()
        self._offset_ns = 0
        self._stop = threading.Event()
        self._snapshots: queue.Queue[Snapshot] = queue.Queue(maxsize=1)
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

    def reset(self, seed: int | None = None) -> None:
        with self._lock:
            self._offset_ns += self.arm.time_ns
            self.arm.reset(seed)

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
        arm, stats = self.arm, self.stats
        first_wall = wall0 = time.monotonic()
        sim_start = sim0 = self.stamp_ns          # (wall0, sim0): the pacing anchor
        next_frame_ns = sim0
        while not self._stop.is_set():
            snapshot = None
            with self._lock:
                arm.step(self.steps_per_state)
                stamp = self.stamp_ns
                state = ArmState(stamp, arm.joint_angles(), arm.joint_velocities(),
                                 arm.joint_efforts(), arm.marker_positions())
                if self.publish_cameras and stamp >= next_frame_ns:
                    snapshot = Snapshot.of(arm.data, stamp)
                    next_frame_ns = max(next_frame_ns + self.camera_period_ns, stamp)
            self.on_state(state)
            if snapshot is not None:
                self._offer(snapshot)
            now = time.monotonic()
            stats.states += 1
            stats.sim_time_s = (stamp - sim_start) / 1e9
            stats.wall_time_s = now - first_wall
            if self.speed_factor > 0:
                ahead = wall0 + (stamp - sim0) / 1e9 / self.speed_factor - now
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -0.5:  # far behind: re-anchor instead of bursting to catch up
                    stats.lag_resets += 1
                    wall0, sim0 = now, stamp

    def _offer(self, snapshot: Snapshot) -> None:
        try:
            self._snapshots.put_nowait(snapshot)
        except queue.Full:
            try:
                self._snapshots.get_nowait()
                self.stats.frames_dropped += 1
            except queue.Empty:
                pass
            self._snapshots.put_nowait(snapshot)

    def _render(self) -> None:
        renderer = SceneRenderer(self.arm.model)
        cfg = self.arm.config
        try:
            while not self._stop.is_set():
                try:
                    snapshot = self._snapshots.get(timeout=0.1)
                except queue.Empty:
                    continue
                t0 = time.monotonic()
                frames = {cam: renderer.render(snapshot, cam, cfg.camera_width, cfg.camera_height)
                          for cam in self.arm.camera_names}
                self.stats.render_s += time.monotonic() - t0
                self.stats.frames += 1
                self.on_frames(snapshot.time_ns, frames)
        finally:
            renderer.close()

    def camera_models(self) -> dict[str, CameraModel]:
        return self.with_arm(lambda arm: {c: arm.camera(c) for c in arm.camera_names})
