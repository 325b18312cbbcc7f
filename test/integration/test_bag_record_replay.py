"""bag_record -> bag -> bag_replay over real DDS with real processes.

A talker publishes contract topics with its send time in each header; the recorder writes
them, the player republishes them to a probe. Checked: the bag has rosbag2's names and layout
(fully qualified topics, one storage file), every message arrives, byte for byte, in order.
A SIGKILLed recorder leaves a bag that is readable after the recovery step and keeps
everything that was made durable, which the recording is again and again while it goes on.
Wall-clock timings are not asserted here: the replay schedule and the flush period are
tested on fake clocks (test/unit/bags/test_playback.py, test_storage.py); the timing of a
real replay is a benchmark figure (`python -m softarm_control.bench.bags`).
"""

from __future__ import annotations

import re
import shutil
import signal
import sqlite3
import sys
import textwrap
import time
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState

from helpers.ros_graph import RosGraph
from softarm_control.bags.storage import BagReader, message_class, reindex, typestore
from softarm_control.ros.runtime import qos_profile
from softarm_msgs import names
from softarm_msgs.convert import stamp_to_ns
from softarm_msgs.qos import LATCHED, QosSpec

pytestmark = pytest.mark.integration

N_JOINT = 150        # 100 Hz
N_MOTOR = 15         # 10 Hz
N_IMAGE = 5          # ~3 Hz 640x480, best effort like the contract's images
CAM = 'cam0'

TALKER = textwrap.dedent('''
    import sys, time
    import numpy as np
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import Image, JointState
    from std_msgs.msg import Float64MultiArray
    from softarm_control.ros.runtime import qos_profile
    from softarm_msgs import convert, names, qos

    n_joint, forever, n_subs = int(sys.argv[1]), sys.argv[2] == 'forever', int(sys.argv[3])
    wanted = sys.argv[4:]   # the topics the recorder was given (none: all of them)
    from softarm_control.ros.runtime import use_large_frame_transport
    use_large_frame_transport()   # full-size frames, as the simulator publishes them
    rclpy.init()
    node = rclpy.create_node('talker')
    js = node.create_publisher(JointState, names.JOINT_STATES, qos_profile(qos.STATE))
    mc = node.create_publisher(Float64MultiArray, names.MOTOR_COMMAND, qos_profile(qos.COMMAND))
    im = node.create_publisher(Image, names.image_raw('cam0'), qos_profile(qos.IMAGE))
    po = node.create_publisher(PoseStamped, names.camera_pose('cam0'), qos_profile(qos.LATCHED))
    po.publish(convert.pose_to_msg(np.zeros(3), np.eye(3), time.monotonic_ns(), 'world'))
    # Start once the recorder (and the live probe) listen to everything: the recorder
    # subscribes when it sees publishers.
    deadline = time.monotonic() + 20
    listened = [p for p in (js, mc, im, po) if p.topic_name.lstrip('/') in wanted] if wanted \
        else [js, mc, im, po]
    while min(p.get_subscription_count() for p in listened) < n_subs:
        if time.monotonic() > deadline:
            sys.exit('no recorder subscribed')
        time.sleep(0.02)
    time.sleep(0.3)
    print('start', flush=True)
    t0 = time.monotonic()
    i = 0
    while forever or i < n_joint:
        due = t0 + i * 0.01
        time.sleep(max(0.0, due - time.monotonic()))
        now = time.monotonic_ns()
        js.publish(convert.joint_state_to_msg(['a', 'b'], [float(i), 0.5], [0.0, 0.0], now))
        if i % 10 == 5:
            mc.publish(convert.motor_to_msg(np.array([(i % 100) / 100.0, 0.25])))
        if i % 30 == 15:
            rgb = np.full((480, 640, 3), i % 256, dtype=np.uint8)
            im.publish(convert.image_to_msg(rgb, now, 'cam0_optical'))
        i += 1
    print('done', i, flush=True)
    time.sleep(1.0)
''')


def _wait_log(graph: RosGraph, name: str, text: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while text not in graph.log(name):
        graph.assert_alive()
        if time.monotonic() > deadline:
            raise AssertionError(f'{name} never printed {text!r}\n{graph.logs()}')
        time.sleep(0.05)


def _wait_exit(graph: RosGraph, name: str, timeout: float = 30.0) -> int:
    proc = graph.procs[name]
    try:
        return proc.wait(timeout=timeout)
    except Exception:
        raise AssertionError(f'{name} did not exit\n{graph.logs()}') from None


TOPICS = [names.JOINT_STATES, names.MOTOR_COMMAND, names.image_raw(CAM), names.camera_pose(CAM)]


def _record(graph: RosGraph, bag: Path, storage: str, n_joint: int, forever: bool = False,
            n_subs: int = 1, topics: tuple[str, ...] = ()) -> None:
    graph.start('bag_record', '-o', str(bag), '-s', storage, *topics, name='record')
    time.sleep(0.5)
    graph.start(sys.executable, '-c', TALKER, str(n_joint), 'forever' if forever else 'n',
                str(n_subs), *topics, name='talker')
    _wait_log(graph, 'talker', 'start')


class RawListener:
    """Raw subscriptions of the probe to TOPICS: (middleware receive time s, topic, bytes)."""

    # Deep histories: the probe shares a loaded machine, it must not be what drops.
    SPECS = {names.JOINT_STATES: QosSpec(depth=1000), names.MOTOR_COMMAND: QosSpec(depth=1000),
             names.image_raw(CAM): QosSpec(depth=100, reliable=False),
             names.camera_pose(CAM): LATCHED}

    def __init__(self, graph: RosGraph, types: dict[str, str]) -> None:
        self.node = graph.probe.node
        self.got: list[tuple[float, str, bytes]] = []
        # The middleware's receive time (wall clock): the probe's executor delay is not
        # what is being measured.
        self.subs = [self.node.create_subscription(
            message_class(types[t]), t,
            lambda data, info, t=t: self.got.append((info['received_timestamp'] / 1e9, t, data)),
            qos_profile(self.SPECS[t]), raw=True) for t in TOPICS]

    def close(self) -> list[tuple[float, str, bytes]]:
        for sub in self.subs:
            self.node.destroy_subscription(sub)
        return self.got


@pytest.mark.heavy(15)
@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_record_then_replay_round_trip(ros_graph: RosGraph, tmp_path: Path, storage: str):
    bag = tmp_path / 'session'
    types = {names.JOINT_STATES: 'sensor_msgs/msg/JointState',
             names.MOTOR_COMMAND: 'std_msgs/msg/Float64MultiArray',
             names.image_raw(CAM): 'sensor_msgs/msg/Image',
             names.camera_pose(CAM): 'geometry_msgs/msg/PoseStamped'}
    live = RawListener(ros_graph, types)  # what the graph saw live
    _record(ros_graph, bag, storage, N_JOINT, n_subs=2)
    _wait_log(ros_graph, 'talker', 'done')
    assert ros_graph.stop('record') == 0, ros_graph.logs()   # it drains its queues first
    ros_graph.stop('talker')
    live_got = live.close()

    with BagReader(bag) as reader:
        assert {t: i.count for t, i in reader.topics.items()} == {
            names.JOINT_STATES: N_JOINT, names.MOTOR_COMMAND: N_MOTOR,
            names.image_raw(CAM): N_IMAGE, names.camera_pose(CAM): 1}, reader.topics
        assert {t: i.msgtype for t, i in reader.topics.items()} == types
        recorded = list(reader.messages())
    store = typestore()
    ext = '.db3' if storage == 'sqlite3' else '.mcap'
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', f'session_0{ext}']
    with AnyReader([bag], default_typestore=store) as anyreader:
        # rosbag2's names: what `ros2 bag record` stores, and what other readers ask for
        assert sorted(c.topic for c in anyreader.connections) == sorted('/' + t for t in TOPICS)
        # Every stored type hash is the one rclpy's type support puts on the wire.
        for conn in anyreader.connections:
            assert conn.digest == store.hash_rihs01(conn.msgtype)
        assert sum(1 for _ in anyreader.messages()) == len(recorded)
    positions = [deserialize_message(m.data, JointState).position[0]
                 for m in recorded if m.topic == names.JOINT_STATES]
    assert positions == [float(i) for i in range(N_JOINT)], 'recorded in order, none lost'

    replayed = RawListener(ros_graph, types)
    # The player waits until it sees a subscriber, then a little more: the probe's side of
    # the match can lag on a loaded machine, and a volatile sample sent before it is lost.
    ros_graph.start('bag_replay', str(bag), '--wait-for-subscribers', '10', '--delay', '1.5',
                    name='replay')
    assert _wait_exit(ros_graph, 'replay') == 0, ros_graph.logs()
    time.sleep(0.3)
    got = replayed.close()

    # The player publishes every message of the bag (its own count); what a subscriber gets
    # is the contract's QoS (keep-last, images best effort), which on a loaded machine may
    # drop a sample: what arrives is checked in order, byte for byte, and most of it arrives.
    sent = re.search(r'\[bag_replay\] (\d+) messages', ros_graph.log('replay'))
    assert sent and int(sent.group(1)) == len(recorded), ros_graph.log('replay')

    def in_order_subset(part: list[bytes], whole: list[bytes]) -> bool:
        rest = iter(whole)
        return all(any(d == w for w in rest) for d in part)

    for topic in TOPICS:
        want = [m.data for m in recorded if m.topic == topic]
        for what, seen in (('replayed', got), ('live', live_got)):
            have = [d for _, t, d in seen if t == topic]
            assert have and in_order_subset(have, want), \
                f'{topic} {what}: {len(have)} of {len(want)}, bytes or order differ'
            assert len(have) >= 0.8 * len(want), f'{topic} {what}: {len(have)} of {len(want)}'


def _durable(bag: Path, scratch: Path) -> int:
    """How many messages of the recording going on in `bag` a crash now would keep, without
    disturbing the recorder. sqlite3: a read-only connection sees the committed transactions
    (a copy taken during a commit could be torn). mcap: the project's own recovery
    (`reindex`) of a copy of the recording so far, its recorder's pid left out."""
    files = [f for f in (bag / '.open').glob('*/*') if f.suffix in ('.db3', '.mcap')]
    if not files:
        return 0                        # not opened yet
    (f,) = files
    if f.suffix == '.db3':
        conn = sqlite3.connect(f'file:{f}?mode=ro', uri=True, timeout=10.0)
        try:
            return int(conn.execute('SELECT count(*) FROM messages').fetchone()[0])
        except sqlite3.OperationalError:
            return 0                    # no table committed yet
        finally:
            conn.close()
    shutil.rmtree(scratch, ignore_errors=True)
    shutil.copytree(bag, scratch, ignore=shutil.ignore_patterns('*.pid'))
    return reindex(scratch)


def _wait_durable(bag: Path, at_least: int, graph: RosGraph, timeout: float = 30.0) -> int:
    deadline = time.monotonic() + timeout
    while (n := _durable(bag, bag.with_name(bag.name + '_copy'))) < at_least:
        graph.assert_alive()
        if time.monotonic() > deadline:
            raise AssertionError(f'the recording holds {n} durable messages after {timeout} s, '
                                 f'wanted {at_least}: it is not made durable while it goes on')
        time.sleep(0.1)
    return n


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_sigkilled_recorder_keeps_what_was_made_durable(ros_graph: RosGraph, tmp_path: Path,
                                                        storage: str):
    """The recording is made durable again and again while it goes on (not only at the end),
    and a SIGKILL takes nothing that was: the bag is recovered in order, with no gap. How much
    a SIGKILL loses in wall time (the flush period plus what a busy recorder had not taken
    from the middleware yet) depends on the machine's load, so it is printed, not asserted;
    the flush period itself is tested on the storage layer (test/unit/bags/test_storage.py).
    """
    bag = tmp_path / 'crash'
    _record(ros_graph, bag, storage, 0, forever=True)
    first = _wait_durable(bag, 50, ros_graph)
    durable = _wait_durable(bag, first + 50, ros_graph)     # and again, while it goes on
    killed_at = time.monotonic_ns()
    ros_graph.stop('record', sig=signal.SIGKILL)
    ros_graph.stop('talker')
    with BagReader(bag, recover=True) as reader:   # what bag_replay and softarm train do
        assert reader.recovered
        kept = sum(1 for _ in reader.messages())
        stamps = [stamp_to_ns(deserialize_message(m.data, JointState).header.stamp)
                  for m in reader.messages([names.JOINT_STATES])]
        positions = [deserialize_message(m.data, JointState).position[0]
                     for m in reader.messages([names.JOINT_STATES])]
    with AnyReader([bag], default_typestore=typestore()) as anyreader:
        assert sum(1 for _ in anyreader.messages()) == kept
    assert kept >= durable, f'{kept} messages recovered, {durable} were durable before the kill'
    assert positions == [float(i) for i in range(len(positions))], 'no gap before the crash'
    lost_s = (killed_at - stamps[-1]) / 1e9
    print(f'[{storage}] SIGKILL: {kept} messages kept ({durable} seen durable before), '
          f'the last {lost_s:.3f} s of joint_states lost')


def test_records_only_the_topics_given(ros_graph: RosGraph, tmp_path: Path):
    bag = tmp_path / 'some'
    _record(ros_graph, bag, 'sqlite3', 30, topics=(names.JOINT_STATES, '/' + names.MOTOR_COMMAND))
    _wait_log(ros_graph, 'talker', 'done')
    assert ros_graph.stop('record') == 0
    with BagReader(bag) as reader:
        assert {t: i.count for t, i in reader.topics.items()} == {
            names.JOINT_STATES: 30, names.MOTOR_COMMAND: 3}


def test_refuses_to_overwrite(ros_graph: RosGraph, tmp_path: Path):
    (tmp_path / 'exists').mkdir()
    proc = ros_graph.start('bag_record', '-o', str(tmp_path / 'exists'), name='record')
    assert proc.wait(timeout=20) != 0
    assert 'exists already, not overwriting' in ros_graph.log('record')


def test_replay_clock_follows_the_bag(ros_graph: RosGraph):
    from rosgraph_msgs.msg import Clock

    from helpers.bad_bags import FIXTURE
    from softarm_msgs.qos import CLOCK, STATE
    got: list[int] = []
    node = ros_graph.probe.node
    sub = node.create_subscription(Clock, names.CLOCK,
                                   lambda m: got.append(stamp_to_ns(m.clock)), qos_profile(CLOCK))
    # a subscriber of every topic played, /clock among them: the wait ends once both match
    # (with joint_states unheard it sat out its whole 10 s, the most of this test's time)
    states = node.create_subscription(JointState, names.JOINT_STATES, lambda m: None,
                                      qos_profile(STATE))
    ros_graph.start('bag_replay', str(FIXTURE), '--clock', '50', '--rate', '20', '--topics',
                    names.JOINT_STATES, '--wait-for-subscribers', '20', name='replay')
    assert _wait_exit(ros_graph, 'replay') == 0, ros_graph.logs()
    assert 'no subscriber after' not in ros_graph.log('replay'), ros_graph.log('replay')
    node.destroy_subscription(sub)
    node.destroy_subscription(states)
    with BagReader(FIXTURE) as reader:
        start, end = reader.start_ns, reader.end_ns
    assert got == sorted(got), 'sim time never goes back'
    assert len(got) >= 2 and start <= got[0] and got[-1] < end
    # (how many ticks at which wall-clock rate: the fake-clock test of the player's schedule)


def test_a_bag_of_another_writer_replays_over_dds(ros_graph: RosGraph):
    """test/data/babble_planar_standard (rosbags' Writer, `/joint_states` ...) on the wire:
    looped, so a probe that matches late still sees one whole pass in order."""
    standard = Path(__file__).resolve().parents[1] / 'data' / 'babble_planar_standard'
    with BagReader(standard) as reader:
        want = [deserialize_message(m.data, JointState).position.tolist()
                for m in reader.messages([names.JOINT_STATES])]
    assert len(want) == 80
    got: list[list[float]] = []
    node = ros_graph.probe.node
    sub = node.create_subscription(JointState, '/' + names.JOINT_STATES,
                                   lambda m: got.append(list(m.position)),
                                   qos_profile(QosSpec(depth=1000)))
    ros_graph.start('bag_replay', str(standard), '--loop', '--rate', '10', '--topics',
                    '/joint_states', '--wait-for-subscribers', '10', name='replay')
    deadline = time.monotonic() + 60
    while len(got) < 2 * len(want) and time.monotonic() < deadline:
        ros_graph.assert_alive()
        time.sleep(0.1)
    ros_graph.stop('replay')
    node.destroy_subscription(sub)
    passes = [i for i in range(len(got) - len(want) + 1) if got[i:i + len(want)] == want]
    assert passes, f'no whole pass of the bag among {len(got)} messages received'
