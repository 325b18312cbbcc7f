"""storage: crash-safe recording (one file, splits on request, recovery after a kill), atomic
writing, CDR without rclpy, bad bags."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from helpers import bad_bags
from softarm_control.bags.storage import (
    BagError,
    BagReader,
    BagWriter,
    RecordingWriter,
    offered_qos,
    reindex,
    to_cdr,
    typestore,
)
from softarm_msgs import convert, names

JS = 'sensor_msgs/msg/JointState'


def joint_cdr(i: int) -> bytes:
    return to_cdr(convert.joint_state_to_msg(['a'], [float(i)], [0.0], i * 1000))


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_one_file_per_recording_with_fully_qualified_names(tmp_path: Path, storage: str):
    bag = RecordingWriter(tmp_path / 'rec', storage)
    bag.add_topic(names.JOINT_STATES, JS, [offered_qos(10, True, False)])
    for i in range(30):
        bag.write(names.JOINT_STATES, i * 1000, joint_cdr(i))
        bag.tick(now=time.monotonic() + 2.0 * i)   # flushes, never splits
    bag.close()
    ext = '.db3' if storage == 'sqlite3' else '.mcap'
    assert sorted(p.name for p in (tmp_path / 'rec').iterdir()) == ['metadata.yaml', f'rec_0{ext}']
    with AnyReader([tmp_path / 'rec'], default_typestore=typestore()) as anyreader:
        assert [c.topic for c in anyreader.connections] == ['/joint_states']
        assert len(list(anyreader.messages())) == 30
    with BagReader(tmp_path / 'rec') as reader:   # by contract name
        assert reader.topics[names.JOINT_STATES].count == 30


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_splits_read_back_in_order_by_both_readers(tmp_path: Path, storage: str):
    bag = RecordingWriter(tmp_path / 'rec', storage, max_duration_s=1.0)
    bag.add_topic(names.JOINT_STATES, JS, [offered_qos(10, True, False)])
    for i in range(30):
        bag.write(names.JOINT_STATES, i * 1000, joint_cdr(i))
        bag.tick(now=time.monotonic() + 2.0 if i % 10 == 9 else None)  # force 3 files
    bag.close()
    assert bag.files == 3
    with BagReader(tmp_path / 'rec') as reader:
        assert reader.topics[names.JOINT_STATES].count == 30
        got = [deserialize_message(m.data, JointState).position[0] for m in reader.messages()]
    assert got == [float(i) for i in range(30)]
    with AnyReader([tmp_path / 'rec'], default_typestore=typestore()) as anyreader:
        assert [anyreader.deserialize(raw, c.msgtype).position[0]
                for c, _, raw in anyreader.messages()] == got


def test_size_limit_splits(tmp_path: Path):
    bag = RecordingWriter(tmp_path / 'rec', 'sqlite3', max_size_bytes=1)
    bag.add_topic(names.JOINT_STATES, JS)
    for i in range(4):
        bag.write(names.JOINT_STATES, i, joint_cdr(i))
        bag.tick(now=time.monotonic() + 5.0)     # a flush finds the file over the limit
    bag.close()
    assert bag.files == 4


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
@pytest.mark.parametrize('split_s', [0.0, 1.0])
def test_a_killed_recording_is_recovered_up_to_its_last_flush(tmp_path: Path, storage: str,
                                                              split_s: float):
    rec = bad_bags.killed_recording(tmp_path / 'rec', storage, split_s)
    with pytest.raises(BagError, match='interrupted recording.*softarm bag-reindex'):
        BagReader(rec)
    with BagReader(rec, recover=True) as reader:
        assert reader.recovered
        stamps = [m.timestamp_ns for m in reader.messages()]
    assert stamps == list(range(7))
    # a standard reader now reads it as it is, fully qualified names and all
    with AnyReader([rec], default_typestore=typestore()) as anyreader:
        assert {c.topic for c in anyreader.connections} == {'/joint_states'}
        assert sorted(t for _, t, _ in anyreader.messages()) == list(range(7))
    assert reindex(rec) == 7                    # idempotent


def test_a_recording_still_going_on_is_not_recovered(tmp_path: Path):
    rec = tmp_path / 'rec'
    code = ('import sys, time\nfrom softarm_control.bags.storage import RecordingWriter\n'
            'bag = RecordingWriter(sys.argv[1])\nprint("open", flush=True)\ntime.sleep(60)\n')
    proc = subprocess.Popen([sys.executable, '-c', code, str(rec)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == 'open'
        with pytest.raises(BagError, match=rf'still being recorded \(bag_record, pid {proc.pid}\)'):
            BagReader(rec, recover=True)
        assert (rec / '.open').is_dir()             # untouched
    finally:
        proc.kill()
        proc.wait()


def test_empty_recording_is_a_valid_empty_bag(tmp_path: Path):
    bag = RecordingWriter(tmp_path / 'rec', 'mcap')
    bag.add_topic(names.JOINT_STATES, JS)
    bag.close()
    with BagReader(tmp_path / 'rec') as reader:
        assert reader.message_count == 0 and list(reader.messages()) == []


def test_writers_refuse_an_existing_folder(tmp_path: Path):
    (tmp_path / 'x').mkdir()
    for make in (RecordingWriter, BagWriter):
        with pytest.raises(BagError, match='exists already'):
            make(tmp_path / 'x')


def test_bag_writer_leaves_nothing_on_error(tmp_path: Path):
    with pytest.raises(RuntimeError):
        with BagWriter(tmp_path / 'out') as writer:
            writer.add_topic(names.JOINT_STATES, JS)
            writer.write(names.JOINT_STATES, 1, joint_cdr(1))
            raise RuntimeError('boom')
    assert list(tmp_path.iterdir()) == []


def test_unknown_type_is_refused_when_writing(tmp_path: Path):
    with BagWriter(tmp_path / 'out') as writer:
        with pytest.raises(BagError, match='my_pkg/msg/Odd'):
            writer.add_topic('odd', 'my_pkg/msg/Odd')


def test_to_cdr_decodes_with_rclpy_to_the_same_message():
    msgs = [convert.joint_state_to_msg(['a', 'b'], [1.0, 2.0], [0.0, 0.1], 123),
            convert.motor_to_msg(np.array([0.1, 0.9])),
            convert.point_to_msg(np.array([1.5, 2.5]), 5, 'cam_optical'),
            convert.image_to_msg(np.arange(72, dtype=np.uint8).reshape(4, 6, 3), 7, 'x'),
            convert.camera_info_to_msg(np.diag([100.0, 100.0, 1.0]), 6, 4, 8, 'x'),
            convert.pose_to_msg(np.ones(3), np.eye(3), 9), convert.clock_msg(11)]
    for msg in msgs:
        assert deserialize_message(to_cdr(msg), type(msg)) == msg, type(msg).__name__


# --- bad bags --------------------------------------------------------------------------------

def test_missing_bag(tmp_path: Path):
    with pytest.raises(BagError, match=f'{tmp_path / "nope"}: no such bag'):
        BagReader(tmp_path / 'nope')


@pytest.mark.parametrize('make, match', [
    (bad_bags.no_metadata, 'no metadata.yaml'),
    (bad_bags.truncated, 'cannot open bag'),
    (bad_bags.corrupt, 'cannot open bag|corrupt'),
])
def test_broken_bag_names_the_bag(tmp_path: Path, make, match):
    bag = make(tmp_path)
    with pytest.raises(BagError, match=match) as info:
        with BagReader(bag) as reader:
            list(reader.messages())
    assert str(bag) in str(info.value)


def test_unknown_type_names_bag_and_topic(tmp_path: Path):
    bag = bad_bags.unknown_type(tmp_path)
    with BagReader(bag) as reader:
        with pytest.raises(BagError, match=r"unknown_type: topic 'odd' has unknown message type"):
            reader.check_types()
        msg = next(reader.messages())
        with pytest.raises(BagError, match="'odd'"):
            reader.decode(msg)


def test_missing_topic_names_bag_and_topic():
    with BagReader(bad_bags.FIXTURE) as reader:
        with pytest.raises(BagError, match=r"babble_planar: missing topic\(s\) \['camera/left/hand_px'\]"):
            reader.require(['camera/left/hand_px'])
        with pytest.raises(BagError, match="'joint_states' has type sensor_msgs/msg/JointState"):
            reader.require([names.JOINT_STATES], 'std_msgs/msg/Float64MultiArray')


def test_corrupt_message_payload_names_topic(tmp_path: Path):
    with BagWriter(tmp_path / 'b') as writer:
        writer.add_topic(names.JOINT_STATES, JS)
        writer.write(names.JOINT_STATES, 1, b'\x00\x01\x00\x00\xff')
    with BagReader(tmp_path / 'b') as reader:
        with pytest.raises(BagError, match="corrupt sensor_msgs/msg/JointState message on 'joint_states'"):
            reader.decode(next(reader.messages()))


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_overlapping_segments_are_merged_in_time_order(tmp_path: Path, storage: str):
    """A busy recorder writes in the order it takes messages: segments overlap in time."""
    bag = RecordingWriter(tmp_path / 'rec', storage, max_duration_s=1.0)
    bag.add_topic(names.JOINT_STATES, JS)
    bag.add_topic('other', JS)
    order = [(names.JOINT_STATES, 10), (names.JOINT_STATES, 30), ('other', 20),   # segment 0
             ('other', 25), (names.JOINT_STATES, 40), ('other', 35)]              # segment 1
    for i, (topic, stamp) in enumerate(order):
        bag.write(topic, stamp, joint_cdr(stamp))
        if i == 2:
            bag.tick(now=time.monotonic() + 5.0)
    bag.close()
    assert bag.files == 2
    with BagReader(tmp_path / 'rec') as reader:
        assert [m.timestamp_ns for m in reader.messages()] == [10, 20, 25, 30, 35, 40]
        assert [m.timestamp_ns for m in reader.messages(['other'], start_ns=22)] == [25, 35]
