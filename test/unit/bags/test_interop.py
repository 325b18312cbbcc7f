"""The project's bags read by independent readers (rosbags' own Reader, the `mcap` +
`mcap-ros2-support` readers), not through softarm_control.bags; and a bag written by another
writer (scripts/make_standard_bag.py: rosbags' Writer directly) replays and trains."""

from __future__ import annotations

from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader
from std_msgs.msg import Float64MultiArray

from helpers import bad_bags
from softarm_control.bags.playback import Player, PlayOptions
from softarm_control.bags.storage import BagReader, RecordingWriter, offered_qos, reindex, to_cdr
from softarm_control.cli.train import train_from_bag
from softarm_msgs import convert, names

STANDARD = Path(__file__).resolve().parents[2] / 'data' / 'babble_planar_standard'
JS = 'sensor_msgs/msg/JointState'
CMD = 'std_msgs/msg/Float64MultiArray'


def record(path: Path, storage: str) -> Path:
    bag = RecordingWriter(path, storage)
    bag.add_topic(names.JOINT_STATES, JS, [offered_qos(10, True, False)])
    bag.add_topic(names.JOINT_COMMAND, CMD, [offered_qos(10, True, False)])
    for i in range(20):
        bag.write(names.JOINT_STATES, 1000 + i, to_cdr(convert.joint_state_to_msg(
            ['shoulder'], [0.1 * i], [0.0], 1000 + i)))
        bag.write(names.JOINT_COMMAND, 1000 + i, to_cdr(Float64MultiArray(data=[i / 20.0])))
    bag.close()
    return path


def test_mcap_readers_find_what_a_ros2_bag_record_bag_has(tmp_path: Path):
    bag = record(tmp_path / 'rec', 'mcap')
    (storage_file,) = bag.glob('*.mcap')
    assert storage_file.name == 'rec_0.mcap'
    with storage_file.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None, 'a complete file has its summary'
        topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert topics == {'/joint_states': JS, '/joint_command': CMD}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        positions = [m.position[0] for _, c, _, m in reader.iter_decoded_messages(
            topics=['/joint_states'])]
    assert positions == pytest.approx([0.1 * i for i in range(20)])


def test_mcap_readers_read_a_killed_recording_after_reindex(tmp_path: Path):
    bag = bad_bags.killed_recording(tmp_path / 'rec', 'mcap')
    assert reindex(bag) == 7
    (storage_file,) = bag.glob('*.mcap')
    with storage_file.open('rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary() is not None, 'rewritten with its summary'
        got = [(c.topic, m.position[0]) for _, c, _, m in reader.iter_decoded_messages()]
    assert got == [('/joint_states', float(i)) for i in range(7)]


def test_rosbags_reader_finds_what_a_ros2_bag_record_bag_has(tmp_path: Path):
    bag = record(tmp_path / 'rec', 'sqlite3')
    reader = Reader(bag)
    reader.open()
    try:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            '/joint_states': JS, '/joint_command': CMD}
        assert reader.message_count == 40
        assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'rec_0.db3']
    finally:
        reader.close()


def test_a_bag_of_another_writer_with_standard_names_replays_and_trains():
    with BagReader(STANDARD) as reader:
        assert names.JOINT_STATES in reader.topics      # '/joint_states' in the bag
        player = Player(reader, PlayOptions(rate=0.0))
        sent: list[str] = []
        stats = player.run(lambda topic, data: sent.append(topic))
        total = reader.message_count
    assert stats.messages == total > 0
    assert '/joint_states' in sent and '/motor_command' in sent
    _smap, report = train_from_bag(STANDARD, 'planar', progress=False)
    assert report.commands == 40 and report.samples >= 30, report.summary()
