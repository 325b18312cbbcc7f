"""A one-line progress display on stderr for long loops (no dependency, no globals)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """`Progress(total, 'babbling')`, then `update(i, note)`; `close()` ends the line.

    Redraws at most every `interval_s` seconds; disabled when `enabled` is False.
    """

    def __init__(self, total: int, label: str, *, enabled: bool = True,
                 stream: TextIO | None = None, interval_s: float = 0.2) -> None:
        self.total = max(int(total), 1)
        self.label = label
        self.enabled = enabled
        self.stream = stream or sys.stderr
        self.interval_s = interval_s
        self._start = time.monotonic()
        self._last = -float('inf')

    def update(self, done: int, note: str = '') -> None:
        now = time.monotonic()
        if not self.enabled or (now - self._last < self.interval_s and done < self.total):
            return
        self._last = now
        frac = min(done / self.total, 1.0)
        bar = '#' * int(frac * 24)
        rate = done / max(now - self._start, 1e-9)
        self.stream.write(f'\r{self.label}: [{bar:<24}] {done}/{self.total} '
                          f'{rate:6.0f}/s {note}'.rstrip() + '  ')
        self.stream.flush()

    def close(self, note: str = '') -> None:
        if self.enabled:
            self.update(self.total, note)
            self.stream.write('\n')
            self.stream.flush()
