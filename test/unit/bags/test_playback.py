"""Player timing and options, on a fake clock (no ROS)."""

from __future__ import annotations

from pathlib import Path

import pytest

from helpers.bad_bags import FIXTURE
from softarm_control.bags.playback import Player, PlayOptions, parse_remaps
from softarm_control.bags.storage import BagError, BagReader, BagWriter, offered_qos, to_cdr
from softarm_msgs import convert, names

JS = 'sensor_msgs/msg/JointState'
PX = 'geometry_msgs/msg/PointStamped'
T0 = 5_000_000_000
JS_OUT, PX_OUT = '/joint_states', '/camera/c/hand_px'   # published fully qualified


class FakeTime:
    """now() / sleep() of a simulated wall clock."""

    def __init__(self) -> None:
        self.t = 100.0

    def now(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        self.t += max(s, 0.0)


@pytest.fixture
def bag(tmp_path: Path) -> Path:
    """joint_states every 100 ms for 1 s, a pixel at 0.25 s and 0.75 s."""
    path = tmp_path / 'b'
    with BagWriter(path) as w:
        w.add_topic(names.JOINT_STATES, JS, [offered_qos(20, True, False)])
        w.add_topic('camera/c/hand_px', PX, [offered_qos(1, True, True)])
        for i in range(10):
            t = T0 + i * 100_000_000
            w.write(names.JOINT_STATES, t, to_cdr(convert.joint_state_to_msg(['a'], [i], [0], t)))
        for t in (T0 + 250_000_000, T0 + 750_000_000):
            w.write('camera/c/hand_px', t, to_cdr(convert.point_to_msg([1.0, 2.0], t, 'c')))
    return path


def play(bag: Path, **opts) -> tuple[list[tuple[float, str]], list[int], object]:
    clock = FakeTime()
    out: list[tuple[float, str]] = []
    stamps: list[int] = []
    with BagReader(bag) as reader:
        player = Player(reader, PlayOptions(**opts))
        with_clock = opts.pop('clock', True)
        stats = player.run(lambda topic, data: out.append((clock.now() - 100.0, topic)),
                           stamps.append if with_clock else None,
                           now=clock.now, sleep=clock.sleep)
    return out, stamps, stats


def test_original_timing_at_rate_1_and_2(bag: Path):
    out, _, stats = play(bag)
    times = [t for t, topic in out if topic == JS_OUT]
    assert times == pytest.approx([i * 0.1 for i in range(10)], abs=1e-9)
    assert [topic for _, topic in out].count(PX_OUT) == 2
    assert [t for t, topic in out if topic != JS_OUT] == pytest.approx([0.25, 0.75])
    assert stats.messages == 12
    out2, _, _ = play(bag, rate=2.0)
    assert [t for t, _ in out2][-1] == pytest.approx(0.45)


def test_rate_zero_does_not_wait(bag: Path):
    out, _, _ = play(bag, rate=0.0)
    assert len(out) == 12 and all(t == 0.0 for t, _ in out)


def test_start_offset_skips_and_shifts(bag: Path):
    out, _, _ = play(bag, start_offset_s=0.5)
    assert [t for t, topic in out if topic == JS_OUT] == pytest.approx(
        [0.0, 0.1, 0.2, 0.3, 0.4])
    assert [t for t, topic in out if topic != JS_OUT] == pytest.approx([0.25])


def test_topic_filter_and_remap(bag: Path):
    out, _, _ = play(bag, topics=('/camera/c/hand_px',),
                     remap=parse_remaps(['camera/c/hand_px:=/other/px']))
    assert [topic for _, topic in out] == ['/other/px', '/other/px']


def test_unqualified_names_of_an_older_bag_play_fully_qualified():
    with BagReader(FIXTURE) as reader:
        assert all(not t.startswith('/') for t in reader.topics)   # as it was recorded
        player = Player(reader, PlayOptions(rate=0.0))
        assert {o.topic for o in player.outputs.values()} == {f'/{t}' for t in reader.topics}


def test_loop_replays_until_stopped(bag: Path):
    clock = FakeTime()
    count = []
    with BagReader(bag) as reader:
        player = Player(reader, PlayOptions(loop=True))
        stats = player.run(lambda t, d: count.append(clock.now()), None, now=clock.now,
                           sleep=clock.sleep, stop=lambda: len(count) >= 30)
    assert stats.passes == 3 and stats.messages == 30
    # The second pass starts right after the first one's last message (at 0.9 s).
    assert count[12] - 100.0 == pytest.approx(0.9)


def test_clock_follows_the_bag_time(bag: Path):
    out, stamps, _ = play(bag, clock_hz=20.0)
    assert stamps == sorted(stamps), 'the clock never goes back within a pass'
    assert stamps[0] == T0 and stamps[-1] == T0 + 900_000_000
    assert len(stamps) >= 12 + 15, 'a clock before each message and at 20 Hz while waiting'


@pytest.mark.parametrize('opts, match', [
    ({'rate': -1.0}, 'rate'),
    ({'start_offset_s': 5.0}, 'past the end'),
    ({'topics': ('nope',)}, r"--topics \['nope'\] not in the bag"),
    ({'remap': (('nope', 'x'),)}, 'remap'),
])
def test_bad_options_are_clear(bag: Path, opts, match):
    with BagReader(bag) as reader:
        with pytest.raises(BagError, match=match):
            Player(reader, PlayOptions(**opts))


def test_parse_remaps_rejects_garbage():
    with pytest.raises(BagError, match='FROM:=TO'):
        parse_remaps(['a=b'])
