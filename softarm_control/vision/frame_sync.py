"""Group per-camera detections by image stamp for triangulation (pure Python).

Frames of different stamps are never mixed: a group is the set of detections of one stamp,
and it is complete when every camera expected for it has reported. Cameras deliver frames
independently (best-effort images may be dropped), so incomplete groups wait in a short
window; a group older than a completed one, or pushed out of the window, is dropped, and
a frame at or before the newest completed stamp (late, or repeated) is ignored. When a
camera's own stamps go back (a simulator reset, a replayed bag), everything starts over.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar('T')


@dataclass(frozen=True)
class StampGroup(Generic[T]):
    stamp_ns: int
    items: dict[str, T]   # camera name -> what it saw at stamp_ns


class StampMatcher(Generic[T]):
    """Collects per-camera items by stamp; `add` returns the groups that became complete."""

    def __init__(self, window: int = 4) -> None:
        if window < 1:
            raise ValueError(f'window: {window} must be >= 1')
        self.window = window
        self._pending: OrderedDict[int, dict[str, T]] = OrderedDict()
        self.dropped = 0    # incomplete groups given up
        self._done: int | None = None   # newest completed stamp; nothing at or before it
        self._last: dict[str, int] = {}  # newest stamp per camera

    def add(self, camera: str, stamp_ns: int, item: T,
            expected: Iterable[str]) -> list[StampGroup[T]]:
        """Record `item` of `camera` at `stamp_ns`; groups complete for `expected` come out.

        A camera not in `expected` (uncalibrated, or silent) is ignored. Fewer than two
        expected cameras can never triangulate: nothing is kept.
        """
        wanted = set(expected)
        if len(wanted) < 2 or camera not in wanted:
            return []
        if stamp_ns < self._last.get(camera, stamp_ns):
            self.reset()   # this camera's clock went back (sim reset, bag loop): start over
        self._last[camera] = stamp_ns
        if self._done is not None and stamp_ns <= self._done:
            return []   # late or repeated frame of a stamp that is over
        group = self._pending.get(stamp_ns)
        if group is None:
            group = self._pending[stamp_ns] = {}
            self._pending = OrderedDict(sorted(self._pending.items()))
        group[camera] = item
        out: list[StampGroup[T]] = []
        if wanted <= set(group):
            out.append(StampGroup(stamp_ns, {c: group[c] for c in sorted(wanted)}))
            self._done = stamp_ns
            # Everything up to this stamp is done: older incomplete groups are stale.
            for stamp in [s for s in self._pending if s <= stamp_ns]:
                if stamp != stamp_ns:
                    self.dropped += 1
                del self._pending[stamp]
        while len(self._pending) > self.window:
            self._pending.popitem(last=False)
            self.dropped += 1
        return out

    def reset(self) -> None:
        self._pending.clear()
        self._done = None
        self._last.clear()

    def pending(self) -> list[int]:
        return list(self._pending)
