"""Write a file whole or not at all: a temp file beside it, fsync, then one rename.

Every file the project writes for people (maps, results, reports, plots) goes through here,
so a crash or Ctrl-C never leaves a half-written file where a good one was.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

import numpy as np


@contextmanager
def atomic_path(path: str | Path, suffix: str = '.tmp') -> Iterator[Path]:
    """A temp path beside `path` to write to; renamed over `path` if the block succeeds.

    For writers that want a file name (matplotlib's savefig, np.savez). The result gets the
    permissions a plain `open` would give (mkstemp makes 0600), and parent folders are made.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f'.{path.name}.', suffix=suffix, dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, 'rb+') as fh:
            os.fsync(fh.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextmanager
def atomic_open(path: str | Path, mode: str = 'w') -> Iterator[IO]:
    """`open(path, mode)` ('w' or 'wb') that only replaces `path` when the block succeeds."""
    if mode not in ('w', 'wb'):
        raise ValueError(f'atomic_open: mode {mode!r} must be "w" or "wb"')
    with atomic_path(path) as tmp, open(tmp, mode) as fh:
        yield fh


def write_text(path: str | Path, text: str) -> Path:
    with atomic_open(path) as fh:
        fh.write(text)
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    with atomic_open(path, 'wb') as fh:
        fh.write(data)
    return Path(path)


def savez(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    """np.savez of `arrays` (no pickle needed to read them back) into `path`, atomically."""
    with atomic_open(path, 'wb') as fh:
        np.savez(fh, **arrays)
    return Path(path)
