"""The Arm API over the real serial path: bridge -> pty -> emulated drive -> MuJoCo SoftArm.

For in-process experiments that must go through the hardware path without ROS: pressure
commands pass `ServoBridge`'s checks and `SerialLink` onto a pseudo-terminal, the
`DriveEmulator` on the other end applies them to the simulated arm, and joint angles come
back as encoder frames. What a serial drive cannot tell (marker positions, cameras, the
target) is read from the emulator's arm, as the cameras would see it.

Differences from driving the simulator directly, on purpose (they are the hardware's):
- physics runs in (scaled) real time, `speed_factor` simulated seconds per wall second;
- commands are streamed at `command_hz` (the bridge's watchdog vents otherwise);
- `settle` sees only what the drive reports: encoder angles at the drive's rate and
  velocities estimated from them (noisy, 12-bit), no chamber pressures; so it waits at
  least `settle_min_s` after a command before it may call the arm settled.
"""

from __future__ import annotations

import dataclasses
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from softarm_control.drive.bridge import Event, JointReading, ServoBridge
from softarm_control.drive.serial_link import SerialLink
from softarm_control.params.servo_bridge import ServoBridgeConfig
from softarm_core.arm_api import CameraModel
from softarm_core.drive_calibration import DriveCalibration
from softarm_sim.drive_emulator import DriveEmulator, EmulatorConfig


@dataclass
class BridgedArmConfig:
    speed_factor: float = 10.0     # simulated seconds per wall second (emulator)
    report_hz: float = 100.0       # drive's encoder rate, per wall second
    command_hz: float = 50.0       # pressure commands re-sent per wall second
    settle_min_s: float = 0.25     # simulated s after a command before "settled" is possible
    wall_timeout_s: float = 30.0   # no encoder reading this long: the link is broken


class LinkBroken(RuntimeError):
    """No encoder readings arrive through the bridge."""


class BridgedArm:
    """An `Arm` (softarm_core.arm_api) whose commands and encoders go over the serial path."""

    def __init__(self, sim_arm, cal: DriveCalibration, bridge_cfg: ServoBridgeConfig | None = None,
                 cfg: BridgedArmConfig | None = None, link: str | Path | None = None) -> None:
        if tuple(cal.joint_names) != tuple(sim_arm.joint_names):
            raise ValueError(f'calibration joints {list(cal.joint_names)} are not the arm\'s '
                             f'{list(sim_arm.joint_names)} in order')
        self.cfg = cfg or BridgedArmConfig()
        self._sim = sim_arm
        self.name = sim_arm.name
        self.joint_names = tuple(sim_arm.joint_names)
        self.camera_names = tuple(sim_arm.camera_names)
        self._tmp = None
        if link is None:
            self._tmp = tempfile.TemporaryDirectory(prefix='bridged_arm_')
            link = Path(self._tmp.name) / 'drive'
        self.emulator = DriveEmulator(sim_arm, cal, link, EmulatorConfig(
            report_hz=self.cfg.report_hz, speed_factor=self.cfg.speed_factor))
        self.bridge = ServoBridge(dataclasses.replace(bridge_cfg or ServoBridgeConfig(),
                                                      port=str(link)), cal)
        self.events: list[Event] = []
        self._cond = threading.Condition()
        self._reading: JointReading | None = None
        self._n_readings = 0
        self._command: np.ndarray | None = None
        self._commanded_at: int | None = None     # drive time (us) of the last command
        self._stop = threading.Event()
        self.emulator.open()
        self._threads = [threading.Thread(target=self.emulator.run, args=(self._stop,),
                                          name='drive_emulator', daemon=True),
                         threading.Thread(target=self._stream, name='command_stream',
                                          daemon=True)]
        self.link = SerialLink(self.bridge, self._on_reading, self.events.append)
        for t in self._threads:
            t.start()
        self.link.start()
        self._wait_readings(1)

    # --- plumbing ----------------------------------------------------------------------------

    def _on_reading(self, reading: JointReading) -> None:
        with self._cond:
            self._reading = reading
            self._n_readings += 1
            self._cond.notify_all()

    def _wait_readings(self, n: int) -> JointReading:
        """Block until `n` more readings arrived; returns the newest."""
        with self._cond:
            target = self._n_readings + n
            if not self._cond.wait_for(lambda: self._n_readings >= target,
                                       timeout=self.cfg.wall_timeout_s):
                raise LinkBroken(f'no encoder frames through the bridge for '
                                 f'{self.cfg.wall_timeout_s:g} s; events: {self.events[-5:]}')
            return self._reading

    def _stream(self) -> None:
        period = 1.0 / self.cfg.command_hz
        while not self._stop.wait(period):
            command = self._command
            if command is not None:
                self.link.command(command)

    def close(self) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self.link.stop()
        self.emulator.shutdown()
        if self._tmp is not None:
            self._tmp.cleanup()

    # --- the Arm protocol --------------------------------------------------------------------

    @property
    def n_motors(self) -> int:
        return len(self.joint_names)

    @property
    def time_ns(self) -> int:
        with self.emulator.lock:
            return self._sim.time_ns

    def reset(self, seed: int | None = None) -> None:
        with self.emulator.lock:
            self._sim.reset(seed)
            self.emulator.resync_clock()
            self._command = self._sim.command_kpa   # hold the home pressures
        self.link.command(self._command)
        self._wait_readings(2)

    def apply_motor(self, motor: np.ndarray) -> None:
        self.apply_pressures(self._sim.motor_pressures(np.asarray(motor, dtype=np.float64)))

    def apply_pressures(self, pressures_kpa: np.ndarray) -> None:
        """(J, 2) kPa through the bridge (CommandRejected, a ValueError, if unsafe)."""
        p = self.bridge.check(pressures_kpa)
        self.link.command(p)
        self._command = p
        self._commanded_at = self._wait_readings(1).drive_time_us

    def step(self, n: int = 1) -> None:
        time.sleep(n * self._sim.timestep_ns * 1e-9 / self.cfg.speed_factor)

    def settle(self, vel_threshold: float | None = None, timeout_s: float | None = None) -> bool:
        """Until every estimated joint speed < threshold for settle_hold_s (simulated, from the
        drive's clock), no sooner than settle_min_s after the last command; or timeout_s."""
        arm_cfg = self._sim.config
        threshold = arm_cfg.settle_velocity if vel_threshold is None else vel_threshold
        timeout = arm_cfg.settle_timeout_s if timeout_s is None else timeout_s
        prev = self._commanded_at
        elapsed = still = 0.0
        while elapsed < timeout:
            r = self._wait_readings(1)
            dt = ((r.drive_time_us - prev) & 0xFFFFFFFF) * 1e-6 if prev is not None else 0.0
            prev = r.drive_time_us
            elapsed += dt
            slow = bool(np.all(np.abs(r.velocity) < threshold))
            still = still + dt if slow and elapsed >= self.cfg.settle_min_s else 0.0
            if still >= arm_cfg.settle_hold_s:
                return True
        return False

    def joint_angles(self) -> np.ndarray:
        with self._cond:
            return self._reading.position.copy()

    def joint_velocities(self) -> np.ndarray:
        with self._cond:
            return self._reading.velocity.copy()

    def marker_positions(self) -> dict[str, np.ndarray]:
        with self.emulator.lock:
            return self._sim.marker_positions()

    def place_target(self, position: np.ndarray) -> None:
        with self.emulator.lock:
            self._sim.place_target(position)

    def camera(self, name: str) -> CameraModel:
        with self.emulator.lock:
            return self._sim.camera(name)

    def render(self, name: str) -> np.ndarray:
        with self.emulator.lock:
            return self._sim.render(name)
