"""Fast DDS shared-memory files left behind by processes that died.

Every Fast DDS participant on this host maps a data segment (`fastdds_<16 hex>`, of the
`segment_size` of `config/fastdds.xml`) and opens ports (`fastdds_port<N>`) in /dev/shm,
each with a lock file (`..._el`, or `..._sl` for ports) that the owner holds while it lives.
A process that exits cleanly removes its files; one that is SIGKILLed, crashes or loses
power leaves them, and they stay in RAM (tmpfs) until the next boot: a crashed simulator
leaves its whole segment. Fast DDS does not collect them itself; its CLI has
`fastdds shm clean`, which the PyPI wheels do not ship. `remove_stale` does the same check:
a lock file that nobody holds (a non-blocking exclusive `flock` succeeds) belongs to a dead
owner, so it and the files it guards can go. A live participant's files are never touched.
Nor are a young lock's: Fast DDS creates a lock file and only then flocks it
(`RobustExclusiveLock::open_and_lock_file`), so a lock file seconds old and unheld may be a
participant starting in another process (a parallel test, a second launch script); removing
its files, or holding our probe lock as it takes its own, would crash it. A dead owner's
lock is still there later, for the next clean.

The launch scripts call it (`softarm shm-clean`) before they start a graph.
"""

from __future__ import annotations

import fcntl
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ['SHM_DIR', 'StaleFiles', 'remove_stale']

SHM_DIR = Path('/dev/shm')
MIN_AGE_S = 10.0   # a lock file younger than this may be a participant starting: leave it

# A segment's or a port's lock file; group 1 is the name of the file it guards.
_LOCK = re.compile(r'(fastdds_(?:[0-9a-f]{16}|port\d+))_(?:el|sl)')


@dataclass(frozen=True)
class StaleFiles:
    """What `remove_stale` found: files removed, their size, and lock files still held."""
    removed: int
    bytes: int
    in_use: int      # held, or too young to judge


def _held(lock: Path) -> bool:
    """True if a live process holds `lock` (our non-blocking exclusive flock fails)."""
    try:
        with open(lock, 'rb') as f:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    except OSError:         # gone meanwhile, or not ours to open: leave it alone
        return True
    return False


def _remove(path: Path) -> int | None:
    """Remove `path`; the bytes it held, or None if it was gone or is not ours to remove."""
    try:
        size = path.stat().st_blocks * 512      # what it holds in RAM, not its apparent size
        path.unlink()
    except OSError:         # gone meanwhile, or another user's in a sticky /dev/shm
        return None
    return size


def _young(lock: Path, min_age_s: float) -> bool:
    """True if `lock` was made less than `min_age_s` ago (a lock file is never written)."""
    try:
        return time.time() - lock.stat().st_mtime < min_age_s
    except OSError:         # gone meanwhile: nothing to judge, leave it alone
        return True


def remove_stale(directory: Path = SHM_DIR, min_age_s: float = MIN_AGE_S) -> StaleFiles:
    """Remove the Fast DDS files in `directory` whose owner is dead.

    For each unheld lock file at least `min_age_s` old: the lock, the file it guards and,
    for a port, its mutex (`sem.<port>_mutex`). A directory that does not exist holds
    nothing stale.
    """
    try:
        names = os.listdir(directory)
    except FileNotFoundError:
        return StaleFiles(0, 0, 0)
    removed = size = in_use = 0
    for name in sorted(names):
        match = _LOCK.fullmatch(name)
        if match is None:
            continue
        lock = directory / name
        if _young(lock, min_age_s) or _held(lock):
            in_use += 1
            continue
        guarded = match.group(1)
        for path in (lock, directory / guarded, directory / f'sem.{guarded}_mutex'):
            freed = _remove(path)
            if freed is not None:
                size += freed
                removed += 1
    return StaleFiles(removed, size, in_use)
