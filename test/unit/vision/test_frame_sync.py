"""Stamp grouping: complete groups only, never mixed stamps, stale groups dropped."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from softarm_control.vision.frame_sync import StampMatcher

LR = ('left', 'right')


def test_a_group_completes_when_every_expected_camera_reported():
    m = StampMatcher()
    assert m.add('left', 10, 'l10', LR) == []
    [g] = m.add('right', 10, 'r10', LR)
    assert g.stamp_ns == 10 and g.items == {'left': 'l10', 'right': 'r10'}
    assert m.pending() == []


def test_different_stamps_are_never_mixed():
    m = StampMatcher()
    assert m.add('left', 10, 'l', LR) == []
    assert m.add('right', 11, 'r', LR) == []
    assert sorted(m.pending()) == [10, 11]


def test_older_incomplete_groups_are_dropped_when_a_newer_completes():
    m = StampMatcher()
    m.add('left', 10, 'l10', LR)          # right's frame 10 was lost
    m.add('left', 20, 'l20', LR)
    [g] = m.add('right', 20, 'r20', LR)
    assert g.stamp_ns == 20 and m.pending() == [] and m.dropped == 1
    assert m.add('right', 10, 'late', LR) == []  # a late frame does not resurrect 10


def test_a_clock_going_back_starts_over():
    m = StampMatcher()
    m.add('left', 100, 'l', LR)
    m.add('right', 100, 'r', LR)
    assert m.add('left', 5, 'l5', LR) == []        # the simulator was reset
    [g] = m.add('right', 5, 'r5', LR)
    assert g.stamp_ns == 5


def test_window_bounds_the_waiting_groups():
    m = StampMatcher(window=3)
    for s in range(10):
        m.add('left', s, s, LR)
    assert m.pending() == [7, 8, 9] and m.dropped == 7


def test_fewer_than_two_cameras_or_an_unexpected_one_keep_nothing():
    m = StampMatcher()
    assert m.add('left', 1, 'x', ['left']) == [] and m.pending() == []
    assert m.add('middle', 1, 'x', LR) == [] and m.pending() == []
    with pytest.raises(ValueError, match='window'):
        StampMatcher(window=0)


@given(st.lists(st.tuples(st.sampled_from(['a', 'b', 'c']), st.integers(0, 6)), max_size=60))
def test_every_group_has_one_stamp_and_all_cameras(events):
    # Each camera's own stamps never go back (no reset); across cameras any interleaving.
    newest: dict[str, int] = {}
    monotone = []
    for cam, stamp in events:
        newest[cam] = max(newest.get(cam, 0), stamp)
        monotone.append((cam, newest[cam]))
    m = StampMatcher(window=4)
    completed = []
    for cam, stamp in monotone:
        for g in m.add(cam, stamp, (cam, stamp), ['a', 'b', 'c']):
            assert set(g.items) == {'a', 'b', 'c'}
            assert all(item == (c, g.stamp_ns) for c, item in g.items.items())
            completed.append(g.stamp_ns)
    # Completed stamps only move forward, each once.
    assert completed == sorted(set(completed))
