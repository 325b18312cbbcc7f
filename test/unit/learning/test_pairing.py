"""The pairing rule: which joint_states and hand pixels belong to which motor command."""

from __future__ import annotations

import numpy as np
import pytest

from softarm_control.learning.pairing import (
    JointEvent,
    MotorEvent,
    PairingRule,
    PixelEvent,
    pair_samples,
    remember,
    remember_view,
)

CAMS = ('left', 'right')
SIZES = [(100, 50), (200, 100)]
FAST, SLOW = np.array([0.5, 0.0]), np.array([0.001, -0.001])


def motor(t, v):
    return MotorEvent(t, np.array([v, v]))


def joint(t, q, vel):
    return JointEvent(t, np.array([q, -q]), vel)


def px(t, cam, u, v):
    return PixelEvent(t, cam, np.array([u, v]))


def test_last_settled_state_and_pixels_after_the_settle_onset():
    events = [
        joint(0, 9.0, SLOW), px(1, 'left', 1, 1), px(1, 'right', 1, 1),   # before any command
        motor(10, 0.2),
        joint(11, 0.1, FAST), px(12, 'left', 10, 10), px(12, 'right', 20, 20),  # moving
        joint(13, 0.2, SLOW), joint(15, 0.3, SLOW),                              # settled at 13
        px(16, 'left', 50, 25), px(17, 'right', 100, 50), px(18, 'left', 60, 30),
        motor(20, 0.7),
        joint(21, 1.0, SLOW), px(22, 'left', 5, 5), px(22, 'right', 10, 10),
    ]
    samples, report = pair_samples(events, CAMS, SIZES)
    assert report.commands == 2 and report.samples == 2
    first, second = samples
    np.testing.assert_array_equal(first.u, [0.2, 0.2])
    np.testing.assert_array_equal(first.theta, [0.3, -0.3])        # the last one, not 13's
    np.testing.assert_allclose(first.r, [60 / 100, 30 / 50, 100 / 200, 50 / 100])
    assert first.settled and first.t_ns == 10
    np.testing.assert_allclose(second.r, [5 / 100, 5 / 50, 10 / 200, 10 / 100])


def test_pixels_of_the_moving_arm_do_not_count():
    events = [motor(0, 0.5), joint(1, 0.0, FAST), px(2, 'left', 1, 1), px(2, 'right', 1, 1),
              joint(3, 0.1, SLOW), px(4, 'left', 2, 2)]     # right camera lost the hand
    samples, report = pair_samples(events, CAMS, SIZES)
    assert samples == [] and report.invisible == 1


def test_unsettled_steps_used_or_skipped_by_the_rule():
    events = [motor(0, 0.5), joint(1, 0.0, SLOW), joint(2, 0.1, FAST),
              px(3, 'left', 1, 1), px(3, 'right', 2, 2), motor(10, 0.1)]
    used, report = pair_samples(events, CAMS, SIZES, PairingRule(unsettled='use'))
    assert len(used) == 1 and not used[0].settled and report.unsettled == 1
    assert report.no_joint_states == 1       # the second command has nothing after it
    skipped, report = pair_samples(events, CAMS, SIZES, PairingRule(unsettled='skip'))
    assert skipped == [] and report.skipped_unsettled == 1


def test_threshold_decides_settled():
    events = [motor(0, 0.5), joint(1, 0.0, np.array([0.05, 0.0])),
              px(2, 'left', 1, 1), px(2, 'right', 1, 1)]
    assert pair_samples(events, CAMS, SIZES, PairingRule(0.1))[0][0].settled
    assert not pair_samples(events, CAMS, SIZES, PairingRule(0.01))[0][0].settled


def test_bad_rule():
    with pytest.raises(ValueError, match='settle velocity'):
        pair_samples([], CAMS, SIZES, PairingRule(settle_velocity=0.0))


def test_remembered_stamps_keep_the_newest_and_gather_every_cameras_view():
    by_stamp: dict = {}
    for stamp in range(5):
        remember(by_stamp, stamp, f'state {stamp}', keep=3)
    assert by_stamp == {2: 'state 2', 3: 'state 3', 4: 'state 4'}
    views: dict = {}
    remember_view(views, 10, 'left', (1.0, 2.0), keep=2)
    remember_view(views, 11, 'left', (3.0, 4.0), keep=2)
    remember_view(views, 10, 'right', (5.0, 6.0), keep=2)    # the other camera, late
    assert views == {10: {'left': (1.0, 2.0), 'right': (5.0, 6.0)}, 11: {'left': (3.0, 4.0)}}
    remember_view(views, 12, 'left', (7.0, 8.0), keep=2)
    assert list(views) == [11, 12]                             # the oldest stamp went
