"""Stamp grouping: complete groups only, never mixed stamps, stale groups dropped; the
shared trigger grid that gives the cameras equal stamps."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from softarm_control.vision.frame_sync import StampMatcher, next_trigger_ns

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


P = 100_000_000   # 10 Hz, ns


def _exposures(start_ns: int, render_ns, until_ns: int, rule=next_trigger_ns) -> list[int]:
    """The stamps a triggered camera exposes at, rendering each frame in render_ns(i) ns."""
    stamps, now, last = [], start_ns, 0
    while now < until_ns:
        last = rule(now, last, P)
        stamps.append(last)
        now = last + render_ns(len(stamps))
    return stamps


def test_a_camera_that_keeps_up_takes_every_trigger_of_the_grid():
    stamps = _exposures(5 * P + 3, lambda i: P // 2, 20 * P)
    assert stamps == [k * P for k in range(6, 21)]
    assert next_trigger_ns(7 * P, 0, P) == 8 * P     # on a grid point: the next one


def test_cameras_that_overrun_the_period_still_expose_together():
    """Two cameras rendering in 1.1 and 1.2 periods, started half a period apart: on the plain
    grid (the next point after the render) they lock onto alternate points and never share a
    stamp; on the nested grids every exposure of the slower one is shared."""
    def plain(now, last, period):
        return (now // period + 1) * period
    until = 400 * P
    renders = (lambda i: 11 * P // 10, lambda i: 12 * P // 10)
    old = [set(_exposures(s, r, until, plain)) for s, r in zip((0, P // 2 + P), renders)]
    assert not old[0] & old[1]          # the defect this rule is for
    new = [_exposures(s, r, until) for s, r in zip((0, P // 2 + P), renders)]
    shared = set(new[0]) & set(new[1])
    assert len(shared) >= len(new[1]) - 2, (new[0][:5], new[1][:5])
    assert all(s % (2 * P) == 0 for s in new[1][1:])   # every other trigger, not slower


def test_jittery_renders_share_most_exposures_and_slow_ones_are_bounded():
    rng = np.random.default_rng(3)
    jitter = [lambda i, r=rng.uniform(0.6, 1.4, 2000): int(r[i % 2000] * P) for _ in range(2)]
    a, b = (_exposures(s, j, 1000 * P) for s, j in zip((0, 3 * P // 7), jitter))
    assert len(set(a) & set(b)) >= 0.5 * min(len(a), len(b))
    # A render far over the period: every 16th trigger at most, never an unbounded wait.
    assert next_trigger_ns(100 * P, P, P) - 100 * P <= 16 * P
    with pytest.raises(ValueError, match='period_ns'):
        next_trigger_ns(0, 0, 0)
