"""An emulated SoftArm servo drive on a pseudo-terminal, backed by a simulated arm.

The emulator opens a pty (`os.openpty`), makes `link` a symlink to its slave side (the
"serial port" the bridge opens), speaks `softarm_core.drive_protocol` on the master side,
and steps the arm's physics in real time (`speed_factor` sim seconds per wall second).
It reports encoder counts at `report_hz` (wall clock), applies SET_PRESSURES and VENT
through `Arm.apply_pressures`, answers READ_STATUS, HEARTBEAT and READ_ENCODERS, and vents
on its own if the host goes silent for `host_timeout_s` (a real drive's last line of defence).

Faults, on request (programmatic API, and the CLI's flags and signals):
- `drop_rate`: each outgoing byte is lost with this probability;
- `corrupt_rate`: each outgoing encoder frame gets bit 14 or 15 of one count flipped after
  the CRC was computed (a receiver that ignored the CRC would see that joint jump by 4 or 8
  revolutions);
- `stall(s)`: silent for s seconds (reads nothing, sends nothing; physics goes on);
- `hang_up(s)`: closes the pty and removes the symlink, recreates both after s seconds
  (a new pty, as when a USB adapter is unplugged and plugged back).

With a `scene` writer the emulator also shares the arm's exact state at a wall-clock rate
for emulated cameras (`softarm_sim.emulated_camera`), whatever the serial line does.

Every command the drive receives is kept in `received` and, with `record`, appended as a
JSON line ({"t": monotonic s, "pty": generation, "kind": ..., "kpa": [[ago, ant], ...]}) so a
test in another process can check what reached the wire.
"""

from __future__ import annotations

import errno
import json
import os
import select
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from softarm_core import drive_protocol as dp
from softarm_core.arm_api import Arm
from softarm_core.drive_calibration import DriveCalibration
from softarm_sim.emulated_camera import SceneWriter


@dataclass
class EmulatorConfig:
    report_hz: float = 100.0       # unsolicited ENCODERS frames per wall second
    speed_factor: float = 1.0      # simulated seconds per wall second
    host_timeout_s: float = 1.0    # vent to 0 kPa when the host is silent this long; 0 = never
    drop_rate: float = 0.0         # per outgoing byte
    corrupt_rate: float = 0.0      # per outgoing ENCODERS frame
    seed: int = 0                  # fault-injection random stream

    def validate(self) -> None:
        if not self.report_hz > 0 or not self.speed_factor > 0:
            raise ValueError('report_hz and speed_factor must be > 0')
        if self.host_timeout_s < 0:
            raise ValueError('host_timeout_s must be >= 0')
        for key in ('drop_rate', 'corrupt_rate'):
            if not 0.0 <= getattr(self, key) <= 1.0:
                raise ValueError(f'{key}: {getattr(self, key)} must be in [0, 1]')


@dataclass
class EmulatorStats:
    frames_received: int = 0
    frames_rejected: int = 0        # decoded badly, or parser errors (CRC, length, type)
    encoder_frames_sent: int = 0
    frames_corrupted: int = 0
    bytes_dropped: int = 0          # by drop_rate
    bytes_unsent: int = 0           # pty buffer full (nobody reading)
    commands_applied: int = 0
    commands_refused: int = 0       # NACKed: out of the arm's range, wrong J
    vents: int = 0
    host_timeouts: int = 0
    hangups: int = 0
    stalls: int = 0
    physics_overruns: int = 0       # fell > 0.1 s behind real time and skipped ahead


@dataclass(frozen=True)
class Received:
    t: float
    pty: int
    kind: str                       # 'set_pressures' | 'vent' | 'refused'
    kpa: list = field(default_factory=list)


class DriveEmulator:
    """One drive on one pty. Call `open()`, then `run(stop)` (or `poll()` in a loop)."""

    def __init__(self, arm: Arm, cal: DriveCalibration, link: str | Path,
                 cfg: EmulatorConfig | None = None, record: str | Path | None = None,
                 clock: Callable[[], float] = time.monotonic,
                 scene: SceneWriter | None = None) -> None:
        self.cfg = cfg or EmulatorConfig()
        self.cfg.validate()
        missing = sorted(set(cal.joint_names) ^ set(arm.joint_names))
        if missing:
            raise ValueError(f'calibration joints {list(cal.joint_names)} do not match the '
                             f"arm's {list(arm.joint_names)} (differ in {missing})")
        self.arm = arm
        self.cal = cal
        self.link = Path(link)
        self.scene = scene   # the state emulated cameras render (softarm_sim.emulated_camera)
        self.stats = EmulatorStats()
        self.received: list[Received] = []
        self.faults = 0
        self._order = np.array([arm.joint_names.index(n) for n in cal.joint_names])
        self._clock = clock
        self._rng = np.random.default_rng(self.cfg.seed)
        self._record = open(record, 'a', buffering=1) if record else None  # noqa: SIM115
        self._parser = dp.FrameParser()
        self._seq = dp.Sequencer()
        self._master: int | None = None
        self._slave: int | None = None
        self.pty_generation = 0
        # Held while the loop touches the arm; take it to use the arm from another thread
        # (reset, markers, target), then call `resync_clock()` if the arm's time changed.
        self.lock = threading.RLock()
        self._hangup_request: float | None = None
        self._reopen_at: float | None = None
        self._stall_until = -1.0
        now = clock()
        self._anchor = (now, arm.time_ns)
        self._next_report = now
        self._last_host = now
        self._parser_errors = 0

    # --- pty -------------------------------------------------------------------------------

    @property
    def is_open(self) -> bool:
        return self._master is not None

    @property
    def slave_name(self) -> str:
        return os.ttyname(self._slave) if self._slave is not None else ''

    def open(self) -> None:
        """A new pty; `link` -> its slave, replaced atomically."""
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.pty_generation += 1
        self._parser.reset()
        tmp = self.link.with_name(f'.{self.link.name}.{os.getpid()}.tmp')
        if tmp.is_symlink():
            tmp.unlink()
        tmp.symlink_to(os.ttyname(slave))
        os.replace(tmp, self.link)

    def close(self) -> None:
        """Close the pty and remove the link (the bridge sees the line hang up)."""
        if self.link.is_symlink():
            self.link.unlink()
        for fd in (self._master, self._slave):
            if fd is not None:
                os.close(fd)
        self._master = self._slave = None

    def shutdown(self) -> None:
        self.close()
        if self.scene is not None:
            self.scene.remove()
        if self._record is not None:
            self._record.close()
            self._record = None

    # --- faults (thread- and signal-safe: they only set fields the loop reads) ---------------

    def hang_up(self, duration_s: float) -> None:
        self._hangup_request = float(duration_s)

    def stall(self, duration_s: float) -> None:
        self._stall_until = self._clock() + float(duration_s)
        self.stats.stalls += 1

    def set_faults(self, drop_rate: float | None = None, corrupt_rate: float | None = None) -> None:
        if drop_rate is not None:
            self.cfg.drop_rate = float(drop_rate)
        if corrupt_rate is not None:
            self.cfg.corrupt_rate = float(corrupt_rate)
        self.cfg.validate()

    # --- the loop ----------------------------------------------------------------------------

    def run(self, stop: threading.Event) -> None:
        while not stop.is_set():
            self.poll(self.wait_s())

    def wait_s(self) -> float:
        """How long `poll` may block: until the next encoder report, at most 10 ms."""
        return max(0.0, min(0.01, self._next_report - self._clock()))

    def poll(self, timeout_s: float = 0.0) -> None:
        """One iteration: faults, physics up to now, input, encoder report, host timeout."""
        if self._hangup_request is not None:
            duration, self._hangup_request = self._hangup_request, None
            if self.is_open:
                self.close()
                self.stats.hangups += 1
            self._reopen_at = self._clock() + duration
        if not self.is_open and self._reopen_at is not None and self._clock() >= self._reopen_at:
            self._reopen_at = None
            self.open()
        stalled = self._clock() < self._stall_until
        ready = False
        if self.is_open and not stalled:
            ready = bool(select.select([self._master], [], [], timeout_s)[0])
        elif timeout_s > 0:
            time.sleep(timeout_s)
        with self.lock:
            if ready:
                self._read()
            self._tick(stalled)

    def _tick(self, stalled: bool) -> None:
        now = self._clock()
        self._advance_physics(now)
        if self.scene is not None:   # cameras see the arm whatever the line does
            self.scene.maybe_write(self.arm.data, self.arm.time_ns, now)
        if stalled or not self.is_open:
            self._next_report = max(self._next_report, now)
            self._last_host = now   # a silent line is not the host's fault
            return
        if now >= self._next_report:
            self._send_encoders()
            self._next_report += 1.0 / self.cfg.report_hz
            if self._next_report < now:   # fell behind: do not burst to catch up
                self._next_report = now + 1.0 / self.cfg.report_hz
        if self.cfg.host_timeout_s > 0 and now - self._last_host > self.cfg.host_timeout_s \
                and not self.faults & dp.FAULT_HOST_TIMEOUT:
            self.stats.host_timeouts += 1
            self.faults |= dp.FAULT_HOST_TIMEOUT
            self._apply('vent', np.zeros((self.cal.n_joints, 2)))

    def resync_clock(self) -> None:
        """Real time restarts from the arm's current time (after `arm.reset()`)."""
        with self.lock:
            self._anchor = (self._clock(), self.arm.time_ns)

    def _advance_physics(self, now: float) -> None:
        wall0, sim0 = self._anchor
        target_ns = sim0 + int((now - wall0) * self.cfg.speed_factor * 1e9)
        dt_ns = self.arm.timestep_ns if hasattr(self.arm, 'timestep_ns') else 1_000_000
        n = (target_ns - self.arm.time_ns) // dt_ns
        max_n = int(0.1 * self.cfg.speed_factor * 1e9 // dt_ns) + 1
        if n > max_n:
            self.stats.physics_overruns += 1
            n = max_n
            self._anchor = (now, self.arm.time_ns + n * dt_ns)
        if n > 0:
            self.arm.step(int(n))

    # --- input -------------------------------------------------------------------------------

    def _read(self) -> None:
        try:
            data = os.read(self._master, 4096)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EIO):  # EIO: no one has the slave open
                return
            raise
        frames = self._parser.feed(data)
        s = self._parser.stats
        errors = s.crc_errors + s.bad_length + s.unknown_type
        if errors > self._parser_errors:
            self.stats.frames_rejected += errors - self._parser_errors
            self._parser_errors = errors
            self.faults |= dp.FAULT_BAD_FRAME
        for frame in frames:
            self._handle(frame)

    def _handle(self, frame: dp.Frame) -> None:
        self.stats.frames_received += 1
        self._last_host = self._clock()
        self.faults &= ~dp.FAULT_HOST_TIMEOUT
        try:
            msg = dp.decode(frame)
        except dp.ProtocolError:
            self._refuse(frame, dp.NACK_BAD_PAYLOAD)
            return
        if isinstance(msg, dp.SetPressures):
            if msg.units.shape[0] != self.cal.n_joints:
                self._refuse(frame, dp.NACK_BAD_PAYLOAD)
            elif self._apply('set_pressures', self.cal.units_to_kpa(msg.units)):
                self._send(dp.Ack(frame.msg_type, frame.seq))
            else:
                self._refuse(frame, dp.NACK_OUT_OF_RANGE)
        elif isinstance(msg, dp.Vent):
            kpa = self.cal.units_to_kpa(np.full((self.cal.n_joints, 2), msg.level))
            if self._apply('vent', kpa):
                self._send(dp.Ack(frame.msg_type, frame.seq))
            else:
                self._refuse(frame, dp.NACK_OUT_OF_RANGE)
        elif isinstance(msg, dp.ReadStatus):
            self._send(dp.Status(self.faults, self.stats.frames_received,
                                 self.stats.frames_rejected))
            self.faults &= ~dp.FAULT_BAD_FRAME
        elif isinstance(msg, dp.HeartbeatReply) or frame.msg_type >= 0x80:
            self._refuse(frame, dp.NACK_BAD_PAYLOAD)   # drive-to-host types sent to the drive
        elif isinstance(msg, dp.Heartbeat):
            self._send(dp.HeartbeatReply(msg.token))
        elif isinstance(msg, dp.ReadEncoders):
            self._send_encoders()

    def _refuse(self, frame: dp.Frame, reason: int) -> None:
        if reason == dp.NACK_BAD_PAYLOAD:
            self.stats.frames_rejected += 1
        self._send(dp.Nack(frame.msg_type, frame.seq, reason))

    def _apply(self, kind: str, kpa_drive_order: np.ndarray) -> bool:
        """Pressures (J, 2) in calibration order to the arm; False if the arm refuses them."""
        kpa = np.empty_like(kpa_drive_order)
        kpa[self._order] = kpa_drive_order
        try:
            self.arm.apply_pressures(kpa)
        except ValueError:   # MessageError is a ValueError: beyond the model's limits
            self.stats.commands_refused += 1
            self._log(Received(self._clock(), self.pty_generation, 'refused',
                               kpa_drive_order.tolist()))
            return False
        if kind == 'vent':
            self.stats.vents += 1
            self.faults |= dp.FAULT_VENTED
        else:
            self.stats.commands_applied += 1
            self.faults &= ~dp.FAULT_VENTED
        self._log(Received(self._clock(), self.pty_generation, kind, kpa_drive_order.tolist()))
        return True

    def _log(self, entry: Received) -> None:
        self.received.append(entry)
        if self._record is not None:
            self._record.write(json.dumps(asdict(entry)) + '\n')

    # --- output ------------------------------------------------------------------------------

    def encoder_counts(self) -> np.ndarray:
        """(J,) counts in calibration order, from the arm's encoder reading."""
        return self.cal.rad_to_counts(self.arm.joint_angles()[self._order])

    def _send_encoders(self) -> None:
        msg = dp.Encoders(int(self.arm.time_ns // 1000) & 0xFFFFFFFF, self.encoder_counts())
        raw = bytearray(self._seq.encode(msg))
        if self.cfg.corrupt_rate > 0 and self._rng.random() < self.cfg.corrupt_rate:
            j = int(self._rng.integers(self.cal.n_joints))
            # payload: u32 time, u8 J, then i32 counts: flip bit 14 or 15 of count j
            raw[dp.HEADER_SIZE + 5 + 4 * j + 1] ^= 1 << int(self._rng.integers(6, 8))
            self.stats.frames_corrupted += 1
        self.stats.encoder_frames_sent += 1
        self._write(bytes(raw))

    def _send(self, msg: dp.Message) -> None:
        self._write(self._seq.encode(msg))

    def _write(self, raw: bytes) -> None:
        if self._master is None:
            return
        if self.cfg.drop_rate > 0:
            keep = self._rng.random(len(raw)) >= self.cfg.drop_rate
            self.stats.bytes_dropped += int((~keep).sum())
            raw = bytes(np.frombuffer(raw, dtype=np.uint8)[keep])
        try:
            n = os.write(self._master, raw)
        except OSError as exc:
            if exc.errno not in (errno.EAGAIN, errno.EIO):
                raise
            n = 0
        self.stats.bytes_unsent += len(raw) - n

    def stats_dict(self) -> dict[str, Any]:
        return {**asdict(self.stats), 'faults': dp.fault_names(self.faults),
                'pty_generation': self.pty_generation, 'sim_time_s': self.arm.time_ns * 1e-9}
