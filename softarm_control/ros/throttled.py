"""Throttling per key: at most one warning per kind of fault and period.

rclpy's `throttle_duration_sec` throttles per call site, so a helper that many callbacks go
through (or one callback for many topics) would let one fault silence all the others; here
the caller's key decides. `ThrottledWarnings` also counts every call, also the silent ones
(diagnostics report the counts).
"""

from __future__ import annotations

import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Protocol


class Throttle:
    """At most one `due(key)` per `period_s` of wall time for each key (`clock`: seconds,
    monotonic by default). Thread-safe."""

    def __init__(self, period_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.period_s = period_s
        self._clock = clock
        self._last: dict[str, float] = {}
        self._lock = threading.Lock()

    def due(self, key: str) -> bool:
        now = self._clock()
        with self._lock:
            last = self._last.get(key)
            if last is not None and now - last < self.period_s:
                return False
            self._last[key] = now
            return True


class _Logger(Protocol):
    def warning(self, message: str) -> object: ...


class ThrottledWarnings:
    """`warn(key, text)` logs at most once per `period_s` per key, and counts every call."""

    def __init__(self, logger: _Logger, period_s: float = 5.0) -> None:
        self.logger = logger
        self.counts: Counter[str] = Counter()     # every call per key, logged or not
        self._throttle = Throttle(period_s)
        self._lock = threading.Lock()

    @property
    def total(self) -> int:
        with self._lock:
            return sum(self.counts.values())

    def warn(self, key: str, text: str) -> bool:
        """Count `key`; log `text` unless `key` was logged less than `period_s` ago."""
        with self._lock:
            self.counts[key] += 1
        if not self._throttle.due(key):
            return False
        self.logger.warning(text)
        return True

    def ignoring(self, what: str, exc: Exception) -> bool:
        """The usual bad-message line: `ignoring <what>: <reason>`, keyed by `what`."""
        return self.warn(what, f'ignoring {what}: {exc}')
