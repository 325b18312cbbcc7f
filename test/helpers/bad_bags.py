"""Broken bags for the error tests, made from the fixture (shared by the bag test modules)."""

from __future__ import annotations

import shutil
import subprocess
import sys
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


_KILLED = """
import os, sys, time
from pathlib import Path
from softarm_control.bags.storage import RecordingWriter, to_cdr
from softarm_msgs import convert
bag = RecordingWriter(Path(sys.argv[1]), sys.argv[2], max_duration_s=float(sys.argv[3]))
bag.add_topic('joint_states', 'sensor_msgs/msg/JointState')
def msg(i):
    return to_cdr(convert.joint_state_to_msg(['a'], [float(i)], [0.0], i))
for i in range(5):
    bag.write('joint_states', i, msg(i))
bag.tick(now=time.monotonic() + 5.0)        # flushed (and, with a duration limit, closed)
for i in range(5, 7):
    bag.write('joint_states', i, msg(i))
bag.tick(now=time.monotonic() + 10.0)       # flushed (a split file: the second one)
bag.max_duration_s = 0.0
for i in range(7, 9):
    bag.write('joint_states', i, msg(i))    # never flushed: lost with the process
os._exit(9)                                 # as SIGKILL: no close, no clean-up
"""


def killed_recording(bag: Path, storage: str, split_s: float = 0.0) -> Path:
    """A RecordingWriter killed as by SIGKILL (in a child process): 7 messages (stamps 0..6)
    flushed, 2 more never flushed; with split_s > 0 the first 5 are in a closed file."""
    done = subprocess.run([sys.executable, '-c', _KILLED, str(bag), storage, str(split_s)],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 9, done.stderr
    return bag
