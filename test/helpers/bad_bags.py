"""Broken bags for the error tests, made from the fixture (shared by the bag test modules)."""

from __future__ import annotations

import shutil
from pathlib import Path

from rosbags.rosbag2 import Writer

FIXTURE = Path(__file__).resolve().parents[1] / 'data' / 'babble_planar'


def storage_file(bag: Path) -> Path:
    return next(p for p in bag.iterdir() if p.suffix in ('.db3', '.mcap'))


def truncated(tmp: Path, src: Path = FIXTURE) -> Path:
    bag = tmp / 'truncated'
    shutil.copytree(src, bag)
    f = storage_file(bag)
    data = f.read_bytes()
    f.write_bytes(data[:len(data) // 2])
    return bag


def corrupt(tmp: Path, src: Path = FIXTURE) -> Path:
    bag = tmp / 'corrupt'
    shutil.copytree(src, bag)
    f = storage_file(bag)
    data = f.read_bytes()
    third = len(data) // 3
    f.write_bytes(data[:200] + bytes(third) + data[200 + third:])
    return bag


def no_metadata(tmp: Path, src: Path = FIXTURE) -> Path:
    bag = tmp / 'no_metadata'
    shutil.copytree(src, bag)
    (bag / 'metadata.yaml').unlink()
    return bag


def unknown_type(tmp: Path) -> Path:
    """A valid bag with a topic of a type nobody here knows."""
    bag = tmp / 'unknown_type'
    with Writer(bag, version=9) as writer:
        conn = writer.add_connection('odd', 'my_pkg/msg/Odd', msgdef='int32 x',
                                     rihs01='RIHS01_' + '0' * 64)
        writer.write(conn, 1, b'\x00\x01\x00\x00\x07\x00\x00\x00')
    return bag
