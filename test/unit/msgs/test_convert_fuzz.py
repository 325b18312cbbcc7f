"""Every `*_from_msg` on arbitrary messages: a valid result or MessageError, nothing else
(no IndexError, no numpy error, no unbounded error text), for what a node subscribes."""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped, Pose, PoseStamped, Quaternion
from hypothesis import given, settings
from hypothesis import strategies as st
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from helpers.message_strategies import any_float, floats, headers
from softarm_msgs import convert
from softarm_msgs.errors import MessageError

NAMES = ['j0', 'j1', 'j2']
#: an error text stays short whatever the message held
MAX_TEXT = 600



def expect_valid_or_message_error(fn, *args):
    try:
        out = fn(*args)
    except MessageError as exc:
        assert len(str(exc)) <= MAX_TEXT, str(exc)[:200]
        return None
    return out


def finite(*arrays) -> bool:
    return all(np.isfinite(np.asarray(a, dtype=np.float64)).all() for a in arrays)


@settings(max_examples=150, deadline=None)
@given(names=st.one_of(st.lists(st.sampled_from(NAMES + ['x', '']), max_size=6),
                       st.lists(st.text(max_size=5), min_size=60, max_size=500)),
       position=floats, velocity=floats, header=headers)
def test_joint_states(names, position, velocity, header):
    msg = JointState(header=header, name=names, position=position, velocity=velocity)
    out = expect_valid_or_message_error(convert.joint_state_from_msg, msg, NAMES)
    if out is not None:
        pos, vel = out
        assert pos.shape == vel.shape == (3,) and finite(pos, vel)


dims = st.lists(st.builds(MultiArrayDimension, label=st.sampled_from(['', 'motor', 'joint',
                                                                       'chamber', 'x',
                                                                       'lattice', 'uv']),
                          size=st.integers(0, 2**32 - 1), stride=st.integers(0, 2**32 - 1)),
                max_size=3)
layouts = st.builds(MultiArrayLayout, dim=dims, data_offset=st.integers(0, 2**32 - 1))


@settings(max_examples=200, deadline=None)
@given(data=floats, layout=layouts, n=st.integers(1, 6))
def test_commands(data, layout, n):
    msg = Float64MultiArray(layout=layout, data=data)
    motor = expect_valid_or_message_error(convert.motor_from_msg, msg, n)
    if motor is not None:
        assert motor.shape == (n,) and finite(motor) and (0 <= motor).all() and (motor <= 1).all()
    kpa = expect_valid_or_message_error(convert.pressures_from_msg, msg, n)
    if kpa is not None:
        assert kpa.shape == (n, 2) and finite(kpa)
    grid = expect_valid_or_message_error(convert.lattice_from_msg, msg)
    if grid is not None:
        assert grid.shape[-1] == 2 and grid.size == len(msg.data) and finite(grid)


@settings(max_examples=150, deadline=None)
@given(header=headers, xyz=st.tuples(any_float, any_float, any_float))
def test_points(header, xyz):
    msg = PointStamped(header=header, point=Point(x=xyz[0], y=xyz[1], z=xyz[2]))
    out = expect_valid_or_message_error(convert.point_from_msg, msg)
    if out is not None:
        assert finite(out[0]) and isinstance(out[1], int)
    uv = expect_valid_or_message_error(convert.pixel_from_msg, msg)
    assert (uv is None) == (out is None)


@settings(max_examples=150, deadline=None)
@given(header=headers, p=st.tuples(any_float, any_float, any_float),
       q=st.tuples(any_float, any_float, any_float, any_float))
def test_poses(header, p, q):
    msg = PoseStamped(header=header, pose=Pose(position=Point(x=p[0], y=p[1], z=p[2]),
                                               orientation=Quaternion(x=q[0], y=q[1], z=q[2],
                                                                      w=q[3])))
    out = expect_valid_or_message_error(convert.pose_from_msg, msg)
    if out is not None:
        position, rotation = out
        assert finite(position, rotation)
        np.testing.assert_allclose(rotation @ rotation.T, np.eye(3), atol=1e-6)


@settings(max_examples=150, deadline=None)
@given(encoding=st.sampled_from(['rgb8', 'bgr8', 'mono8', 'rgba8', '16UC1', '', 'x' * 300]),
       height=st.integers(0, 2**32 - 1), width=st.integers(0, 2**32 - 1),
       step=st.integers(0, 2**32 - 1), small=st.tuples(st.integers(0, 9), st.integers(0, 9)),
       extra=st.integers(0, 8), consistent=st.booleans())
def test_images(encoding, height, width, step, small, extra, consistent):
    if consistent:                       # a small image whose sizes agree (or nearly)
        width, height = small
        step = 3 * width + extra
        data = bytes(step * height + (0 if extra % 2 else extra))
    else:
        data = bytes(min(step, 1000))
    msg = Image(height=height, width=width, encoding=encoding, step=step, data=data)
    rgb = expect_valid_or_message_error(convert.image_from_msg, msg)
    if rgb is not None:
        assert rgb.dtype == np.uint8 and rgb.shape == (msg.height, msg.width, 3)


@settings(max_examples=150, deadline=None)
@given(k=st.one_of(st.lists(any_float, min_size=9, max_size=9),
                   st.just([0.0] * 9),
                   st.tuples(st.floats(1, 1e4), st.floats(1, 1e4)).map(
                       lambda f: [f[0], 0, 320, 0, f[1], 240, 0, 0, 1])),
       d=st.lists(any_float, max_size=20), size=st.tuples(st.integers(0, 5000),
                                                          st.integers(0, 5000)))
def test_camera_info(k, d, size):
    msg = CameraInfo(width=size[0], height=size[1], distortion_model='plumb_bob')
    msg.k = [float(x) for x in k]
    msg.d = d
    out = expect_valid_or_message_error(convert.camera_info_from_msg, msg)
    if out is not None:
        kk, dd, w, h = out
        assert finite(kk, dd) and kk[0, 0] > 0 and kk[1, 1] > 0 and w > 0 and h > 0
        assert dd.size in convert.DISTORTION_LENGTHS
    if all(x == 0 for x in k):
        assert out is None                   # an uncalibrated camera is never taken


values = st.one_of(st.text(max_size=30), st.sampled_from(['true', 'false', 'inf', 'nan', '-1',
                                                          '0', '1e400', '3', 'outcome']))


@settings(max_examples=150, deadline=None)
@given(name=st.sampled_from([convert.PRACTICE_STATUS, 'other']),
       pairs=st.lists(st.tuples(st.sampled_from(list(convert.PRACTICE_KEYS) + ['x']), values),
                      max_size=12),
       complete=st.booleans())
def test_practice_reports(name, pairs, complete):
    got = dict(pairs)
    if complete:
        for key in convert.PRACTICE_KEYS:
            got.setdefault(key, '1')
    msg = DiagnosticStatus(name=name, values=[KeyValue(key=k, value=v) for k, v in got.items()])
    event = expect_valid_or_message_error(convert.practice_from_msg, msg)
    if event is not None:
        assert isinstance(event.task, int) and not math.isnan(event.delta)
