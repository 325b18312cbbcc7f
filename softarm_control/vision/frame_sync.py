"""Group per-camera detections by image stamp for triangulation (pure Python).

Frames of different stamps are never mixed: a group is the set of detections of one stamp,
and it is complete when every camera expected for it has reported. Cameras deliver frames
independently (best-effort images may be dropped), so incomplete groups wait in a short
window; a group older than a completed one, or pushed out of the window, is dropped, and
a frame at or before the newest completed stamp (late, or repeated) is ignored. When a
camera's own stamps go back (a simulator reset, a replayed bag), everything starts over.

Equal stamps come from a trigger: the simulator renders every camera of one state; emulated
cameras, and real ones with `sync: grid`, expose on a shared wall-clock grid
(`next_trigger_ns`) and are stamped with their grid time.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Generic, TypeVar

T = TypeVar('T')

MAX_TRIGGER_LEVEL = 4   # at most every 2**4 = 16th trigger of the grid


def next_trigger_ns(now_ns: int, last_ns: int, period_ns: int) -> int:
    """The wall time (ns) of a triggered camera's next exposure after `now_ns`.

    The rig's trigger fires on the grid of multiples of `period_ns` since the epoch, and a
    camera exposes on the next grid point. A camera that took longer than a period since
    its last exposure at `last_ns` (a slow render under load) cannot take every trigger; it
    takes every 2**k-th, the smallest k for which it keeps up: the next multiple of
    2**k * period_ns. Those grids nest, so the cameras of a rig keep sharing every exposure
    of the slowest one. Without the nesting, two cameras that both overrun a period can lock
    onto alternate grid points and never expose together (no stereo pair, no world point).
    `last_ns` <= 0: no exposure yet.
    """
    if period_ns <= 0:
        raise ValueError(f'period_ns: {period_ns} must be > 0')
    step = period_ns
    if last_ns > 0:
        for _ in range(MAX_TRIGGER_LEVEL):
            if now_ns - last_ns < step:
                break
            step *= 2
    return (now_ns // step + 1) * step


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
