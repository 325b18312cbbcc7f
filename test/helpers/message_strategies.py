"""Hypothesis strategies for the contract's message types, valid and (mostly) not: NaN and
infinite values, oversized arrays, wrong encodings and sizes, zero matrices, stamps out of
order. `messages(msg_type)` gives one for any type a node subscribes."""

from __future__ import annotations

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped, Pose, PoseStamped, Quaternion
from hypothesis import strategies as st
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import (
    Bool,
    Empty,
    Float64MultiArray,
    Header,
    MultiArrayDimension,
    MultiArrayLayout,
    String,
)

any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
floats = st.one_of(st.lists(any_float, max_size=12),
                   st.lists(st.floats(-1e3, 1e3), min_size=0, max_size=3000))
texts = st.text(max_size=300)
stamps = st.builds(Time, sec=st.integers(-2**31, 2**31 - 1), nanosec=st.integers(0, 2**32 - 1))
headers = st.builds(Header, stamp=stamps, frame_id=st.one_of(
    texts, st.sampled_from(['', 'world', 'overhead_optical'])))
joint_names = st.one_of(st.lists(st.sampled_from(['shoulder', 'elbow', 'wrist', 'j0', 'x', '']),
                                 max_size=6),
                        st.lists(st.text(max_size=5), min_size=60, max_size=300))


def joint_states() -> st.SearchStrategy[JointState]:
    return st.builds(JointState, header=headers, name=joint_names, position=floats,
                     velocity=floats, effort=floats)


def float_arrays() -> st.SearchStrategy[Float64MultiArray]:
    dims = st.lists(st.builds(MultiArrayDimension,
                              label=st.sampled_from(['', 'motor', 'joint', 'chamber', 'x',
                                                     'lattice', 'uv']),
                              size=st.integers(0, 2**32 - 1), stride=st.integers(0, 2**32 - 1)),
                    max_size=3)
    layouts = st.builds(MultiArrayLayout, dim=dims,
                        data_offset=st.one_of(st.just(0), st.integers(0, 2**32 - 1)))
    return st.builds(Float64MultiArray, layout=layouts,
                     data=st.one_of(floats, st.lists(st.floats(0, 1), min_size=1, max_size=6)))


def points() -> st.SearchStrategy[PointStamped]:
    return st.builds(PointStamped, header=headers,
                     point=st.builds(Point, x=any_float, y=any_float, z=any_float))


def poses() -> st.SearchStrategy[PoseStamped]:
    return st.builds(PoseStamped, header=headers, pose=st.builds(
        Pose, position=st.builds(Point, x=any_float, y=any_float, z=any_float),
        orientation=st.builds(Quaternion, x=any_float, y=any_float, z=any_float, w=any_float)))


@st.composite
def images(draw) -> Image:
    encoding = draw(st.sampled_from(['rgb8', 'bgr8', 'mono8', 'rgba8', '16UC1', '', 'x' * 300]))
    if draw(st.booleans()):                  # small, sizes (nearly) agreeing
        width, height, extra = draw(st.integers(0, 12)), draw(st.integers(0, 12)), \
            draw(st.integers(0, 4))
        step = 3 * width + extra
        data = bytes(draw(st.sampled_from([step * height, step * height + 1,
                                           max(step * height - 1, 0)])))
    else:                                     # sizes that promise far more than is there
        width, height = draw(st.integers(0, 2**32 - 1)), draw(st.integers(0, 2**32 - 1))
        step = draw(st.integers(0, 2**32 - 1))
        data = bytes(draw(st.integers(0, 600)))
    return Image(header=draw(headers), height=height, width=width, encoding=encoding,
                 step=step, data=data)


@st.composite
def camera_infos(draw) -> CameraInfo:
    msg = CameraInfo(header=draw(headers), width=draw(st.integers(0, 5000)),
                     height=draw(st.integers(0, 5000)),
                     distortion_model=draw(st.sampled_from(['plumb_bob', '', 'equidistant'])))
    msg.k = draw(st.one_of(st.just([0.0] * 9), st.lists(any_float, min_size=9, max_size=9)))
    msg.d = draw(st.lists(any_float, max_size=20))
    return msg


def practice_reports() -> st.SearchStrategy[DiagnosticStatus]:
    keys = st.sampled_from(['kind', 'task', 'iteration', 'delta', 'delta_hat', 'reached',
                            'replayed', 'stamp_ns', 'x'])
    values = st.one_of(st.text(max_size=20), st.sampled_from(
        ['true', 'false', 'inf', 'nan', '-1', '0', '1e400', 'outcome', 'iteration', 'task']))
    return st.builds(DiagnosticStatus, name=st.sampled_from(
        ['cerebellar_corrector/practice', 'other']), message=texts,
        values=st.lists(st.builds(KeyValue, key=keys, value=values), max_size=10))


STRATEGIES = {JointState: joint_states, Float64MultiArray: float_arrays, PointStamped: points,
              PoseStamped: poses, Image: images, CameraInfo: camera_infos,
              DiagnosticStatus: practice_reports, Bool: lambda: st.builds(Bool, data=st.booleans()),
              Empty: lambda: st.just(Empty()),
              String: lambda: st.builds(String, data=st.one_of(texts, st.sampled_from(
                  ['<robot name="x"/>', '<robot>', '<?xml version="1.0"?><robot name="a">'
                   '<joint name="j" type="revolute"/></robot>', ''])))}


def messages(msg_type: type) -> st.SearchStrategy:
    """Messages of `msg_type` (KeyError for a type without a strategy here)."""
    return STRATEGIES[msg_type]()
