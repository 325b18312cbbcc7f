"""Runs a `ServoBridge` over a real serial port (pyserial) in a background thread.

No rclpy: the node and in-process harnesses both use it. The thread owns the port (the only
reader and writer); `command()` from any thread queues frames under a lock and the thread
writes them within one poll period. Port errors (the drive hanging up, a USB adapter
unplugged, a write that cannot complete) close the port and hand over to the bridge's
reconnect back-off.
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from collections.abc import Callable

import numpy as np
import serial

from softarm_control.drive.bridge import Diagnostic, Event, JointReading, ServoBridge

POLL_S = 0.004  # read timeout: bounds the latency of commands, vents and the watchdog


class SerialLink:
    """One bridge, one port, one thread."""

    def __init__(self, bridge: ServoBridge, on_reading: Callable[[JointReading], None],
                 on_event: Callable[[Event], None],
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.bridge = bridge
        self._on_reading = on_reading
        self._on_event = on_event
        self._clock = clock
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._port: serial.Serial | None = None
        self._thread = threading.Thread(target=self._run, name='serial_link', daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        """Vent first (the bridge's shutdown rule; it refuses commands from then on), then
        end the thread and close the port."""
        with self._lock:
            self._write_now(self.bridge.shutdown(self._clock()))
            events = self.bridge.take_events()
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._close()
        self._emit([], events)

    # --- calls from other threads ------------------------------------------------------------

    def command(self, pressures_kpa: np.ndarray) -> bool:
        """ServoBridge.command under the lock; raises CommandRejected."""
        with self._lock:
            return self.bridge.command(pressures_kpa, self._clock())

    def emergency_stop(self, reason: str) -> None:
        """Vent now: the VENT frame is written from the calling thread, not at the port
        thread's next turn."""
        with self._lock:
            self.bridge.emergency_stop(self._clock(), reason)
            out = self.bridge.take_output()
            events = self.bridge.take_events()
            self._write_now(out)
        self._emit([], events)

    def reset_emergency_stop(self) -> bool:
        with self._lock:
            done = self.bridge.reset_emergency_stop(self._clock())
            events = self.bridge.take_events()
        self._emit([], events)
        return done

    def _write_now(self, out: bytes) -> None:
        """Write under the lock (the port thread writes under it too: frames never interleave)."""
        port = self._port
        if out and port is not None:
            try:
                port.write(out)
                port.flush()
            except (serial.SerialException, OSError):
                pass   # the port thread sees the failure on its next read and reconnects

    def reject(self, reason: str) -> None:
        with self._lock:
            self.bridge.reject(reason)

    def diagnostic(self) -> Diagnostic:
        with self._lock:
            return self.bridge.diagnostic(self._clock())

    # --- the thread --------------------------------------------------------------------------

    def _open(self, now: float) -> None:
        try:
            port = serial.Serial(self.bridge.cfg.port, self.bridge.cfg.baud, timeout=POLL_S,
                                 write_timeout=0.2, exclusive=True)
            port.reset_input_buffer()  # what queued up while nobody listened is stale
        except (serial.SerialException, OSError, ValueError) as exc:
            with self._lock:
                self.bridge.open_failed(now, str(exc))
            return
        self._port = port
        with self._lock:
            self.bridge.connected(now)

    def _close(self) -> None:
        if self._port is not None:
            try:
                self._port.close()
            except (serial.SerialException, OSError):
                pass
            self._port = None

    def _drop(self, reason: str) -> None:
        self._close()
        with self._lock:
            self.bridge.disconnected(self._clock(), reason)

    def _run(self) -> None:
        while not self._stop.is_set():
            now = self._clock()
            if self._port is None:
                with self._lock:
                    due = self.bridge.reconnect_due(now)
                if due:
                    self._open(now)
                else:
                    time.sleep(POLL_S)
                with self._lock:
                    events = self.bridge.take_events()
                self._emit([], events)
                continue
            try:
                data = self._port.read(max(1, self._port.in_waiting))
            except (serial.SerialException, OSError) as exc:
                self._drop(f'read: {exc}')
                continue
            now = self._clock()
            failed = ''
            with self._lock:
                readings = self.bridge.receive(data, now) if data else []
                self.bridge.tick(now)
                out = self.bridge.take_output()
                reopen = self.bridge.wants_reopen
                if out:
                    try:
                        self._port.write(out)
                    except (serial.SerialException, OSError) as exc:
                        failed = f'write: {exc}'
            if failed:
                self._drop(failed)
            if reopen and self._port is not None:
                self._drop(f'no encoder frames for {self.bridge.cfg.reopen_after_s:g} s')
            with self._lock:
                events = self.bridge.take_events()
            self._emit(readings, events)

    def _emit(self, readings: list[JointReading], events: list[Event]) -> None:
        # A failing callback must not end the thread: the watchdog runs here.
        try:
            for event in events:
                self._on_event(event)
            for reading in readings:
                self._on_reading(reading)
        except Exception:  # noqa: BLE001
            traceback.print_exc(file=sys.stderr)
