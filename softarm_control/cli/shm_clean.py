"""`softarm shm-clean`: remove Fast DDS shared-memory files whose process died.

A node that is SIGKILLed or crashes leaves its shared-memory segment in /dev/shm, in RAM until
the next boot (`softarm_control.ros.shared_memory`). The launch scripts run this before they
start a graph; run it by hand after crashes. Files of live processes are never touched.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from softarm_control.ros.shared_memory import SHM_DIR, remove_stale


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--dir', type=Path, default=SHM_DIR,
                        help=f'the shared-memory directory (default {SHM_DIR})')
    parser.add_argument('--quiet', action='store_true', help='print nothing when nothing is stale')


def run(args: argparse.Namespace) -> int:
    found = remove_stale(args.dir)
    if found.removed or not args.quiet:
        print(f'shm-clean: removed {found.removed} stale Fast DDS file(s), '
              f'{found.bytes / 2**20:.1f} MiB, left by processes that died; '
              f'{found.in_use} in use')
    return 0
