"""The servo bridge's logic: link state machine, command safety, watchdog, encoder readings.

Pure: no rclpy, no serial port. Time is passed in (`now`, monotonic seconds) and bytes go
in and out through `receive()` and `take_output()`, so every rule below is unit-testable
with a fake clock. `softarm_control.drive.serial_link` drives it over pyserial;
`softarm_control.nodes.servo_bridge` adds ROS topics.

Link states

    DISCONNECTED --connected()--> SYNCING --encoder frame--> ACTIVE
         ^                           |  ^                       |
         |                           |  +--- no encoders for ---+  (stall)
         +----- disconnected() ------+       link_timeout_s
                (port error, or SYNCING for longer than reopen_after_s: reopen)

Safety rules
- SET_PRESSURES is sent only in ACTIVE, i.e. after encoders were read on this connection;
  commands that arrive in any other state are dropped and counted (`not_ready`).
- A command must be (J, 2), finite, and inside [min_kpa, max_kpa] everywhere, else it is
  rejected whole (no clamping) and counted; the caller warns (throttled).
- Watchdog: when no *valid* command arrived for `watchdog_timeout_s`, the bridge sends
  VENT to `safe_vent_kpa` once (again after the next valid command times out). VENT is
  always safe, so it is also sent right after every (re)connect (the drive's state after a
  drop is unknown) and by `shutdown()`.
- Slow first movement: after every vent (start-up, reconnect, watchdog, emergency stop) the
  pressures the drive gets approach the commanded ones at most `first_move_kpa_s` per
  chamber (from the vent level; the bridge keeps stepping between commands), until a
  command was reached; then commands go out as they come. The arm's first movement, to
  the rest posture the controllers command first, is slow whatever they command.
- Emergency stop (`emergency_stop`): VENT at once, then every command is refused until
  `reset_emergency_stop` (the next movement is slewed again).
- Dry run (`dry_run`): SET_PRESSURES is never written; an event says what would have been
  sent (at most one per `dry_run_print_s`, with the count since the last). VENT, heartbeats
  and encoder reads go on, so the rest of the graph runs as on the real arm.
- Reopening backs off: reconnect_min_s, doubling per failed attempt, up to reconnect_max_s;
  back to the minimum once encoders were read.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from softarm_control.params.servo_bridge import ServoBridgeConfig
from softarm_core import drive_protocol as dp
from softarm_core.drive_calibration import DriveCalibration


class LinkState(Enum):
    DISCONNECTED = 'disconnected'
    SYNCING = 'syncing'      # port open, waiting for encoders; no pressure commands
    ACTIVE = 'active'


@dataclass
class BridgeCounters:
    commands_sent: int = 0
    commands_rejected: int = 0   # out of limits, NaN, wrong layout
    not_ready: int = 0           # valid commands dropped because the link was not ACTIVE
    vents: int = 0               # VENT frames sent (watchdog, reconnect, shutdown)
    watchdog_trips: int = 0
    connects: int = 0
    disconnects: int = 0
    open_failures: int = 0
    stalls: int = 0
    encoder_frames: int = 0
    bad_payload: int = 0         # CRC-valid frames that do not decode or have the wrong J
    acks: int = 0
    nacks: int = 0
    emergency_stops: int = 0


@dataclass(frozen=True)
class JointReading:
    """One encoder frame: position, velocity (J,) rad, rad/s; `drive_time_us` from the drive."""

    position: np.ndarray
    velocity: np.ndarray
    drive_time_us: int
    received_at: float


@dataclass(frozen=True)
class Event:
    """Something the operator should read; level 'info' | 'warn' | 'error'."""

    level: str
    text: str


@dataclass(frozen=True)
class Diagnostic:
    level: int               # 0 OK, 1 WARN, 2 ERROR (diagnostic_msgs/DiagnosticStatus)
    message: str
    values: dict[str, str] = field(default_factory=dict)


class CommandRejected(ValueError):
    """A pressure command that must not reach the drive; the text says why."""


class ServoBridge:
    """The bridge between pressure commands and the drive's frames, for one drive."""

    def __init__(self, cfg: ServoBridgeConfig, cal: DriveCalibration) -> None:
        cfg.validate()
        cfg.check_calibration(cal)
        self.cfg = cfg
        self.cal = cal
        self.parser = dp.FrameParser()
        self.counters = BridgeCounters()
        self.state = LinkState.DISCONNECTED
        self.faults = 0
        self.drive_frames_rejected = 0
        self._seq = dp.Sequencer()
        self._out = bytearray()
        self._events: list[Event] = []
        self._vent_units = cal.vent_units(cfg.safe_vent_kpa)
        self._last_command = -math.inf        # time of the last valid command
        self._vented = False                  # vent sent since the last valid command
        self._last_encoder = -math.inf
        self._state_since = 0.0
        self._next_heartbeat = 0.0
        self._next_status = 0.0
        self._next_request = 0.0
        self._next_attempt = 0.0
        self._backoff = cfg.reconnect_min_s
        self._heartbeat_token = 0
        self._wants_reopen = False
        self._window: deque[tuple[float, np.ndarray]] = deque()  # (drive s, position (J,))
        self._drive_s = 0.0          # the drive's clock, unwrapped
        self._prev_us: int | None = None
        self.last_reading: JointReading | None = None
        self.estopped = False
        self.shut_down = False
        # The slow first movement: pressures (J, 2) last given to the drive, and the command
        # they approach; None = not slewing.
        self._sent = np.full((cal.n_joints, 2), cfg.safe_vent_kpa)
        self._slew_to: np.ndarray | None = None
        self._slew_armed = cfg.first_move_kpa_s > 0
        self._slew_at = 0.0
        self._dry_printed = -math.inf
        self._dry_count = 0

    # --- output and events -------------------------------------------------------------------

    def take_output(self) -> bytes:
        """Bytes to write to the port now (empty when disconnected)."""
        out = bytes(self._out)
        self._out.clear()
        return out

    def take_events(self) -> list[Event]:
        events, self._events = self._events, []
        return events

    def _send(self, msg: dp.Message) -> None:
        if self.state is not LinkState.DISCONNECTED:
            self._out += self._seq.encode(msg)

    def _event(self, level: str, text: str) -> None:
        self._events.append(Event(level, text))

    def _set_state(self, state: LinkState, now: float) -> None:
        self.state = state
        self._state_since = now

    # --- connection life cycle ---------------------------------------------------------------

    def reconnect_due(self, now: float) -> bool:
        return self.state is LinkState.DISCONNECTED and now >= self._next_attempt

    def connected(self, now: float) -> None:
        """The port was (re)opened: vent (state unknown), ask for encoders and status."""
        self.counters.connects += 1
        self.parser.reset()
        self._out.clear()
        self._prev_us = None
        self._window.clear()
        self._set_state(LinkState.SYNCING, now)
        self._event('info', f'port open ({self.cfg.port}); waiting for encoders')
        self._vent(now)
        self._request_sync(now)

    def open_failed(self, now: float, reason: str) -> None:
        self.counters.open_failures += 1
        self._schedule_reconnect(now, f'cannot open {self.cfg.port}: {reason}')

    def disconnected(self, now: float, reason: str) -> None:
        """The port dropped (or is being reopened): forget partial input and queued output."""
        if self.state is LinkState.DISCONNECTED:
            return
        self.counters.disconnects += 1
        self._set_state(LinkState.DISCONNECTED, now)
        self._wants_reopen = False
        self._out.clear()
        self.parser.reset()
        self._schedule_reconnect(now, f'link lost ({reason})')

    def _schedule_reconnect(self, now: float, text: str) -> None:
        self._next_attempt = now + self._backoff
        self._event('error', f'{text}; retrying in {self._backoff:.2f} s')
        self._backoff = min(2.0 * self._backoff, self.cfg.reconnect_max_s)

    @property
    def wants_reopen(self) -> bool:
        """SYNCING for longer than reopen_after_s: the caller should close and reopen."""
        return self._wants_reopen

    # --- commands ----------------------------------------------------------------------------

    def check(self, pressures_kpa: np.ndarray) -> np.ndarray:
        """The command as a validated (J, 2) array, else CommandRejected naming the problem."""
        p = np.asarray(pressures_kpa, dtype=np.float64)
        j = self.cal.n_joints
        if p.shape != (j, 2):
            raise CommandRejected(f'shape {p.shape}, expected ({j}, 2)')
        if not np.isfinite(p).all():
            raise CommandRejected(f'{int((~np.isfinite(p)).sum())} value(s) NaN or inf')
        lo, hi = self.cfg.min_kpa, self.cfg.max_kpa
        out = (p < lo) | (p > hi)
        if out.any():
            i, c = (int(x) for x in np.argwhere(out)[0])
            raise CommandRejected(f'{self.cal.joint_names[i]} {("agonist", "antagonist")[c]} '
                                  f'{p[i, c]:.6g} kPa outside [{lo:g}, {hi:g}] kPa '
                                  f'({int(out.sum())} value(s) out of limits)')
        return p

    def reject(self, reason: str) -> CommandRejected:
        """Count a command refused before it reached `command` (e.g. a bad message layout)."""
        self.counters.commands_rejected += 1
        return CommandRejected(reason)

    def command(self, pressures_kpa: np.ndarray, now: float) -> bool:
        """Validate and (if ACTIVE) send a pressure command. True if it was sent.

        Raises CommandRejected for an unsafe command (counted; never sent). A valid command
        feeds the watchdog even when the link is not ready, since it shows the controller lives,
        but it is sent only in ACTIVE.
        """
        if self.estopped or self.shut_down:
            self.counters.commands_rejected += 1
            raise CommandRejected('bridge shut down (vented)' if self.shut_down else
                                  'emergency stop engaged (reset_emergency_stop to move again)')
        try:
            p = self.check(pressures_kpa)
        except CommandRejected:
            self.counters.commands_rejected += 1
            raise
        self._last_command = now
        self._vented = False
        if self.state is not LinkState.ACTIVE:
            self.counters.not_ready += 1
            return False
        if self._slew_armed:                  # the first movement since a vent: start slewing
            self._slew_armed, self._slew_at = False, now
            self._slew_to = p
            self._slew_step(now)
        elif self._slew_to is not None:       # slewing: a new goal, same pace
            self._slew_to = p
            self._slew_step(now)
        else:
            self._set_pressures(p, now)
        self.counters.commands_sent += 1
        return True

    def _vent_kpa(self) -> np.ndarray:
        return np.full((self.cal.n_joints, 2), self.cfg.safe_vent_kpa)

    def _slew_step(self, now: float) -> None:
        """Move the drive's pressures towards the slew target by what the rate allows."""
        step = self.cfg.first_move_kpa_s * max(0.0, now - self._slew_at)
        self._slew_at = now
        p = self._sent + np.clip(self._slew_to - self._sent, -step, step)
        if np.array_equal(p, self._slew_to):
            self._slew_to = None              # reached: commands go out as they come
            self._event('info', 'first movement done: commands pass unslewed')
        self._set_pressures(p, now)

    def _set_pressures(self, p: np.ndarray, now: float) -> None:
        self._sent = p
        if not self.cfg.dry_run:
            self._send(dp.SetPressures(self.cal.kpa_to_units(p)))
            return
        self._dry_count += 1
        if now - self._dry_printed >= self.cfg.dry_run_print_s:
            rows = ', '.join(f'{n} {a:.1f}/{b:.1f}' for n, (a, b) in zip(self.cal.joint_names, p))
            self._event('info', f'dry-run, not sent ({self._dry_count} command(s)): '
                                f'SET_PRESSURES kPa {rows}')
            self._dry_printed, self._dry_count = now, 0

    def emergency_stop(self, now: float, reason: str) -> None:
        """Vent at once and refuse every command until `reset_emergency_stop`."""
        self.estopped = True
        self.counters.emergency_stops += 1
        self._vent(now)
        self._event('error', f'EMERGENCY STOP ({reason}): vented to {self.cfg.safe_vent_kpa:g} '
                             'kPa; commands refused until reset_emergency_stop')

    def reset_emergency_stop(self, now: float) -> bool:
        """Accept commands again (the next movement is slewed). False if none was engaged."""
        if not self.estopped:
            return False
        self.estopped = False
        self._event('warn', 'emergency stop reset: commands accepted again (first movement slow)')
        return True

    def _watchdog_expired(self, now: float) -> bool:
        return now - self._last_command >= self.cfg.watchdog_timeout_s

    def _vent(self, now: float) -> None:
        self._send(dp.Vent(self._vent_units))
        self._vented = True
        self._sent = self._vent_kpa()
        self._slew_to = None
        self._slew_armed = self.cfg.first_move_kpa_s > 0
        self.counters.vents += 1

    def shutdown(self, now: float) -> bytes:
        """The last bytes to write before closing: vent to the safe pressure; commands are
        refused from now on."""
        self.shut_down = True
        if self.state is not LinkState.DISCONNECTED:
            self._vent(now)
            self._event('info', f'shutdown: venting to {self.cfg.safe_vent_kpa:g} kPa')
        return self.take_output()

    # --- time --------------------------------------------------------------------------------

    def tick(self, now: float) -> None:
        """Watchdog, stall detection, heartbeat and status polling; call every few ms."""
        if self.state is LinkState.DISCONNECTED:
            return
        if self.state is LinkState.ACTIVE:
            if self._slew_to is not None and not self._vented and now - self._slew_at >= 0.01:
                self._slew_step(now)   # keep moving between commands
            if now - self._last_encoder > self.cfg.link_timeout_s:
                self.counters.stalls += 1
                self._set_state(LinkState.SYNCING, now)
                self._event('error', f'no encoder frame for {now - self._last_encoder:.3f} s: '
                                     'link stalled; pressure commands held until encoders return')
            elif not self._vented and self._watchdog_expired(now):
                self.counters.watchdog_trips += 1
                self._vent(now)
                age = now - self._last_command
                self._event('warn', f'watchdog: no valid pressure_command for '
                            f'{"ever" if math.isinf(age) else f"{age:.3f} s"}; venting to '
                            f'{self.cfg.safe_vent_kpa:g} kPa')
        if self.state is LinkState.SYNCING:
            self._wants_reopen = now - self._state_since > self.cfg.reopen_after_s
            if now >= self._next_request:
                self._request_sync(now)
        if now >= self._next_heartbeat:
            self._heartbeat_token = (self._heartbeat_token + 1) & 0xFFFFFFFF
            self._send(dp.Heartbeat(self._heartbeat_token))
            self._next_heartbeat = now + self.cfg.heartbeat_period_s
        if now >= self._next_status:
            self._send(dp.ReadStatus())
            self._next_status = now + self.cfg.status_period_s

    def _request_sync(self, now: float) -> None:
        self._send(dp.ReadEncoders())
        self._send(dp.ReadStatus())
        self._next_request = now + self.cfg.heartbeat_period_s

    # --- input -------------------------------------------------------------------------------

    def receive(self, data: bytes, now: float) -> list[JointReading]:
        """Bytes read from the port -> encoder readings (one per ENCODERS frame)."""
        readings = []
        for frame in self.parser.feed(data):
            try:
                msg = dp.decode(frame)
            except dp.ProtocolError as exc:
                self.counters.bad_payload += 1
                self._event('warn', f'bad frame from the drive: {exc}')
                continue
            if isinstance(msg, dp.Encoders):
                reading = self._on_encoders(msg, now)
                if reading is not None:
                    readings.append(reading)
            elif isinstance(msg, dp.Status):
                self._on_status(msg)
            elif isinstance(msg, dp.Ack):
                self.counters.acks += 1
            elif isinstance(msg, dp.Nack):
                self.counters.nacks += 1
                self._event('warn', f'drive refused {_type_name(msg.refused_type)} seq '
                                    f'{msg.refused_seq}: reason {msg.reason}')
        return readings

    def _on_encoders(self, msg: dp.Encoders, now: float) -> JointReading | None:
        if msg.counts.size != self.cal.n_joints:
            self.counters.bad_payload += 1
            self._event('warn', f'encoder frame with {msg.counts.size} joints, calibration has '
                                f'{self.cal.n_joints}')
            return None
        self.counters.encoder_frames += 1
        position = self.cal.counts_to_rad(msg.counts)
        velocity = self._estimate_velocity(msg.time_us, position)
        self._last_encoder = now
        self._backoff = self.cfg.reconnect_min_s
        if self.state is LinkState.SYNCING:
            self._set_state(LinkState.ACTIVE, now)
            self._wants_reopen = False
            self._event('info', 'encoders read: link active')
        self.last_reading = JointReading(position, velocity, msg.time_us, now)
        return self.last_reading

    def _estimate_velocity(self, time_us: int, position: np.ndarray) -> np.ndarray:
        """(J,) rad/s: least-squares slope of the positions within velocity_window_s.

        Finite differences of 12-bit, noisy encoders at 100 Hz are ~0.1 rad/s of noise, too
        much to tell a settled arm (0.02 rad/s); a 0.2 s slope brings it to a few mrad/s.
        """
        dt = 0.0 if self._prev_us is None else ((time_us - self._prev_us) & 0xFFFFFFFF) * 1e-6
        self._prev_us = time_us
        if not 0 < dt <= 2.0:          # first frame, or a gap (reconnect, arm reset): restart
            self._window.clear()
        self._drive_s += dt
        self._window.append((self._drive_s, position))
        while len(self._window) > 2 and \
                self._drive_s - self._window[1][0] >= self.cfg.velocity_window_s:
            self._window.popleft()
        if len(self._window) < 2:
            return np.zeros_like(position)
        t = np.array([w[0] for w in self._window])
        x = np.array([w[1] for w in self._window])
        tc = t - t.mean()
        return tc @ (x - x.mean(axis=0)) / (tc @ tc)

    def _on_status(self, msg: dp.Status) -> None:
        serious = msg.faults & ~dp.FAULT_VENTED
        if serious != (self.faults & ~dp.FAULT_VENTED) and serious:
            self._event('warn', f'drive faults: {dp.fault_names(serious)}')
        self.faults = msg.faults
        self.drive_frames_rejected = msg.frames_rejected

    # --- health ------------------------------------------------------------------------------

    def diagnostic(self, now: float) -> Diagnostic:
        age = now - self._last_encoder
        if self.state is LinkState.ACTIVE:
            serious = self.faults & ~dp.FAULT_VENTED
            level, message = (1, f'drive faults {dp.fault_names(serious)}') if serious \
                else (0, 'link active')
        elif self.state is LinkState.SYNCING:
            level, message = 2, 'port open, no encoder frames'
        else:
            level, message = 2, f'disconnected from {self.cfg.port}'
        if self.estopped:
            level, message = 2, f'EMERGENCY STOP engaged; {message}'
        elif self.cfg.dry_run:
            message = f'dry run (no SET_PRESSURES sent); {message}'
        values = {'emergency_stop': str(self.estopped).lower(),
                  'dry_run': str(self.cfg.dry_run).lower(),
                  'first_move_slewing': str(self._slew_to is not None).lower(),
                  'state': self.state.value, 'port': self.cfg.port,
                  'encoder_age_s': 'never' if math.isinf(age) else f'{age:.3f}',
                  'vented': str(self._vented).lower(),
                  'drive_faults': ','.join(dp.fault_names(self.faults)) or 'none',
                  'drive_frames_rejected': str(self.drive_frames_rejected)}
        values.update({k: str(v) for k, v in self.counters.__dict__.items()})
        values.update({f'parser_{k}': str(v) for k, v in self.parser.stats.as_dict().items()})
        return Diagnostic(level, message, values)


def _type_name(msg_type: int) -> str:
    try:
        return dp.MsgType(msg_type).name
    except ValueError:
        return f'0x{msg_type:02x}'
