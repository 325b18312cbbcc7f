"""Round trips and validation of the contract's conversions, and their CDR wire form."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from softarm_msgs import convert as cv
from softarm_msgs import names
from softarm_msgs.errors import MessageError

NAMES = ('shoulder', 'elbow', 'wrist')
TYPESTORE = get_typestore(Stores.ROS2_KILTED)
finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


def cdr_roundtrip(msg, type_name):
    """rclpy's CDR bytes decode with rosbags, and rosbags' bytes decode with rclpy to `msg`.

    Fast-CDR may end a sample with up to 7 bytes of final alignment padding (not always
    zero; eProsima/Fast-CDR#299) that rosbags' strict size check refuses, so the rclpy bytes
    are read with that padding cut, and nothing else.
    """
    raw = bytes(serialize_message(msg))
    for cut in range(8):
        try:
            decoded = TYPESTORE.deserialize_cdr(raw[:len(raw) - cut], type_name)
            break
        except Exception:  # noqa: BLE001 - SerdeError for a wrong size; try less padding
            continue
    else:
        raise AssertionError(f'rosbags cannot decode rclpy CDR of {type_name}')
    ours = bytes(TYPESTORE.serialize_cdr(decoded, type_name))
    assert deserialize_message(ours, type(msg)) == msg
    return decoded


# --- joint states -------------------------------------------------------------------------

@given(arrays(np.float64, 3, elements=finite), arrays(np.float64, 3, elements=finite),
       st.integers(0, 2**40))
def test_joint_state_round_trip(pos, vel, stamp):
    msg = cv.joint_state_to_msg(NAMES, pos, vel, stamp)
    p, v = cv.joint_state_from_msg(msg, NAMES)
    np.testing.assert_array_equal(p, pos)
    np.testing.assert_array_equal(v, vel)
    assert cv.stamp_to_ns(msg.header.stamp) == stamp


def test_joint_state_reorders_by_name_and_cdr():
    msg = cv.joint_state_to_msg(('wrist', 'shoulder', 'elbow'), [3.0, 1.0, 2.0], [0, 0, 0], 5)
    p, _ = cv.joint_state_from_msg(msg, NAMES)
    np.testing.assert_array_equal(p, [1.0, 2.0, 3.0])
    decoded = cdr_roundtrip(msg, 'sensor_msgs/msg/JointState')
    assert list(decoded.name) == ['wrist', 'shoulder', 'elbow']
    np.testing.assert_array_equal(decoded.position, [3.0, 1.0, 2.0])


@pytest.mark.parametrize('mutate, field', [
    (lambda m: m.name.__setitem__(0, 'knee'), 'unknown joint'),
    (lambda m: setattr(m, 'name', ['shoulder', 'elbow']), 'missing joint'),
    (lambda m: setattr(m, 'position', [0.0, float('nan'), 0.0]), 'position'),
    (lambda m: setattr(m, 'velocity', [0.0, 0.0]), 'velocity'),
])
def test_joint_state_errors_name_the_field(mutate, field):
    msg = cv.joint_state_to_msg(NAMES, [0, 0, 0], [0, 0, 0], 0)
    mutate(msg)
    with pytest.raises(MessageError, match=field):
        cv.joint_state_from_msg(msg, NAMES)


def test_joint_state_without_velocity_is_zero_velocity():
    msg = cv.joint_state_to_msg(NAMES, [1, 2, 3], [0, 0, 0], 0)
    msg.velocity = []
    _, v = cv.joint_state_from_msg(msg, NAMES)
    np.testing.assert_array_equal(v, 0)


# --- pressures and motor vectors --------------------------------------------------------------

@given(arrays(np.float64, (5, 2), elements=st.floats(0, 600)))
def test_pressure_round_trip(p):
    msg = cv.pressures_to_msg(p)
    assert [d.label for d in msg.layout.dim] == ['joint', 'chamber']
    np.testing.assert_array_equal(cv.pressures_from_msg(msg, 5), p)


def test_pressure_cdr_keeps_layout():
    msg = cv.pressures_to_msg(np.arange(10.0).reshape(5, 2))
    decoded = cdr_roundtrip(msg, 'std_msgs/msg/Float64MultiArray')
    assert [(d.label, d.size, d.stride) for d in decoded.layout.dim] == [('joint', 5, 10), ('chamber', 2, 2)]
    back = deserialize_message(serialize_message(msg), type(msg))
    np.testing.assert_array_equal(cv.pressures_from_msg(back, 5), np.arange(10.0).reshape(5, 2))


def test_pressure_errors():
    msg = cv.pressures_to_msg(np.zeros((5, 2)))
    with pytest.raises(MessageError, match=r"contradicts the expected \[\('joint', 4\), \('chamber', 2\)\]"):
        cv.pressures_from_msg(msg, 4)
    msg.layout.dim[0].label = 'dof'
    with pytest.raises(MessageError, match=r"layout.dim: \[\('dof', 5\)"):
        cv.pressures_from_msg(msg, 5)
    msg = cv.pressures_to_msg(np.zeros((5, 2)))
    msg.data = msg.data[:-1]
    with pytest.raises(MessageError, match='pressure_command.data: expected shape 10'):
        cv.pressures_from_msg(msg, 5)
    with pytest.raises(MessageError, match='NaN'):
        cv.pressures_to_msg(np.array([[np.nan, 0.0]]))
    with pytest.raises(MessageError, match='expected shape Nx2'):
        cv.pressures_to_msg(np.zeros((5, 3)))


@given(arrays(np.float64, st.integers(1, 8), elements=st.floats(0, 1)))
def test_motor_round_trip(v):
    msg = cv.motor_to_msg(v)
    np.testing.assert_array_equal(cv.motor_from_msg(msg, v.size), v)


def test_motor_errors():
    with pytest.raises(MessageError, match=r'motor_command.data\[1\] = 1.5 is outside'):
        cv.motor_to_msg([0.5, 1.5])
    msg = cv.motor_to_msg([0.5, 0.5, 0.5])
    with pytest.raises(MessageError, match=r"contradicts the expected \[\('motor', 4\)\]"):
        cv.motor_from_msg(msg, 4)
    with pytest.raises(MessageError, match='joint_command'):
        cv.motor_from_msg(msg, 2, field='joint_command')
    msg.data = [0.5, float('inf'), 0.5]
    with pytest.raises(MessageError, match='inf'):
        cv.motor_from_msg(msg, 3)


@given(arrays(np.float64, st.integers(1, 8), elements=st.floats(0, 1)),
       st.integers(0, 2**62))
def test_answer_round_trip(v, stamp_ns):
    msg = cv.answer_to_msg(v, stamp_ns)
    got, stamp = cv.answer_from_msg(msg, v.size)
    np.testing.assert_array_equal(got, v)
    assert stamp == stamp_ns


def test_answer_errors():
    with pytest.raises(MessageError, match=r'answer.position\[0\] = -0.1 is outside'):
        cv.answer_to_msg([-0.1, 0.5], 7)
    msg = cv.answer_to_msg([0.5, 0.5, 0.5], 7)
    with pytest.raises(MessageError, match='answer.position'):
        cv.answer_from_msg(msg, 4)
    msg.header.stamp.nanosec = 1_000_000_000
    with pytest.raises(MessageError, match='answer.header.stamp'):
        cv.answer_from_msg(msg, 3)


def plain(data) -> Float64MultiArray:
    """A command as `ros2 topic pub ... "{data: [...]}"` sends it: empty layout."""
    return Float64MultiArray(data=[float(x) for x in data])


def test_plain_data_commands_are_accepted_in_the_documented_order():
    # forward_command_controller convention: no layout, the length is what counts.
    np.testing.assert_array_equal(cv.motor_from_msg(plain([0.8, 0.2, 0.7]), 3, field='joint_command'),
                                  [0.8, 0.2, 0.7])
    p = cv.pressures_from_msg(plain([100, 200, 300, 400]), 2)
    np.testing.assert_array_equal(p, [[100, 200], [300, 400]])  # rows joints, cols (ago, ant)
    # Unlabeled dimensions of the right sizes are no contradiction either.
    msg = cv.pressures_to_msg(p)
    for d in msg.layout.dim:
        d.label = ''
    np.testing.assert_array_equal(cv.pressures_from_msg(msg, 2), p)


@pytest.mark.parametrize('data, n, match', [
    ([0.5, 0.5], 3, 'joint_command.data: expected shape 3, got 2'),
    ([0.5, 0.5, 0.5, 0.5], 3, 'expected shape 3, got 4'),
    ([0.5, float('nan'), 0.5], 3, 'NaN or inf'),
    ([0.5, float('inf'), 0.5], 3, 'NaN or inf'),
    ([0.5, 1.2, 0.5], 3, r'joint_command.data\[1\] = 1.2 is outside the normalized range'),
    ([], 3, 'expected shape 3, got 0'),
])
def test_plain_joint_command_errors(data, n, match):
    with pytest.raises(MessageError, match=match):
        cv.motor_from_msg(plain(data), n, field='joint_command')


def test_plain_pressure_command_errors():
    with pytest.raises(MessageError, match='pressure_command.data: expected shape 10, got 9'):
        cv.pressures_from_msg(plain([1.0] * 9), 5)
    with pytest.raises(MessageError, match='NaN or inf'):
        cv.pressures_from_msg(plain([1.0] * 9 + [float('-inf')]), 5)
    # A layout that says something else than the data's documented shape is refused, even
    # when the number of values matches.
    msg = plain([1.0] * 10)
    msg.layout.dim = [MultiArrayDimension(label='chamber', size=2, stride=10),
                      MultiArrayDimension(label='joint', size=5, stride=5)]
    with pytest.raises(MessageError, match='contradicts'):
        cv.pressures_from_msg(msg, 5)
    msg.layout.dim = [MultiArrayDimension(label='', size=10, stride=10)]
    with pytest.raises(MessageError, match='contradicts'):
        cv.pressures_from_msg(msg, 5)
    msg = plain([1.0] * 10)
    msg.layout.data_offset = 2
    with pytest.raises(MessageError, match='data_offset: 2, must be 0'):
        cv.pressures_from_msg(msg, 5)


def test_motor_layout_of_another_size_contradicts():
    msg = plain([0.5, 0.5, 0.5])
    msg.layout.dim = [MultiArrayDimension(label='motor', size=2, stride=2)]
    with pytest.raises(MessageError, match='contradicts'):
        cv.motor_from_msg(msg, 3)


@given(arrays(np.float64, 5, elements=st.floats(0, 1)), st.floats(10, 600))
def test_motor_pressure_mapping_inverts_below_saturation(v, stiffness):
    p = cv.motor_to_pressures(v, stiffness, max_kpa=600)
    np.testing.assert_allclose(p.sum(axis=1), stiffness)
    np.testing.assert_allclose(cv.pressures_to_motor(p), v, atol=1e-12)


def test_motor_to_pressures_rejects_bad_stiffness():
    with pytest.raises(MessageError, match='stiffness_kpa'):
        cv.motor_to_pressures([0.5], -1.0, max_kpa=600)


# --- points, poses, clock -----------------------------------------------------------------

def test_points():
    msg = cv.point_to_msg([12.25, 7.5], 42, 'cam0_optical')
    assert msg.point.z == 0.0
    uv, stamp = cv.pixel_from_msg(msg)
    np.testing.assert_array_equal(uv, [12.25, 7.5])
    assert stamp == 42
    xyz, _ = cv.point_from_msg(cv.point_to_msg([1, 2, 3], 0, names.WORLD_FRAME))
    np.testing.assert_array_equal(xyz, [1, 2, 3])
    cdr_roundtrip(msg, 'geometry_msgs/msg/PointStamped')
    with pytest.raises(MessageError, match='point'):
        cv.point_to_msg([1, 2, 3, 4], 0, 'world')


@settings(max_examples=50)
@given(arrays(np.float64, 3, elements=st.floats(-np.pi, np.pi)))
def test_pose_round_trip(angles):
    a, b, c = angles
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    rot = rz @ ry @ rx
    pos, back = cv.pose_from_msg(cv.pose_to_msg([0.1, -0.2, 1.5], rot, 0))
    np.testing.assert_allclose(back, rot, atol=1e-9)
    np.testing.assert_allclose(pos, [0.1, -0.2, 1.5])


def test_pose_rejects_non_rotation():
    with pytest.raises(MessageError, match='rotation'):
        cv.pose_to_msg([0, 0, 0], np.diag([1.0, 1.0, -1.0]), 0)


def test_clock_and_stamps():
    msg = cv.clock_msg(3_000_000_123)
    assert (msg.clock.sec, msg.clock.nanosec) == (3, 123)
    decoded = cdr_roundtrip(msg, 'rosgraph_msgs/msg/Clock')
    assert decoded.clock.nanosec == 123
    with pytest.raises(MessageError, match='negative'):
        cv.ns_to_stamp(-1)


# --- images and calibration -----------------------------------------------------------------

def test_image_round_trip_and_bgr():
    rgb = np.random.default_rng(0).integers(0, 255, (4, 6, 3), dtype=np.uint8)
    msg = cv.image_to_msg(rgb, 7, 'cam0_optical')
    np.testing.assert_array_equal(cv.image_from_msg(msg), rgb)
    msg.encoding = 'bgr8'
    np.testing.assert_array_equal(cv.image_from_msg(msg), rgb[:, :, ::-1])
    decoded = cdr_roundtrip(msg, 'sensor_msgs/msg/Image')
    assert decoded.width == 6 and decoded.step == 18


@pytest.mark.parametrize('mutate, field', [
    (lambda m: setattr(m, 'encoding', 'mono16'), 'encoding'),
    (lambda m: setattr(m, 'height', 0), 'empty'),
    (lambda m: setattr(m, 'step', 5), 'step'),
    (lambda m: setattr(m, 'data', bytes(10)), 'image.data'),
])
def test_bad_images(mutate, field):
    msg = cv.image_to_msg(np.zeros((4, 6, 3), np.uint8), 0, 'c')
    mutate(msg)
    with pytest.raises(MessageError, match=field):
        cv.image_from_msg(msg)


def test_camera_info():
    k = np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]])
    msg = cv.camera_info_to_msg(k, 640, 480, 0, 'cam0_optical')
    kk, d, w, h = cv.camera_info_from_msg(msg)
    np.testing.assert_array_equal(kk, k)
    assert (w, h, d.size) == (640, 480, 5)
    cdr_roundtrip(msg, 'sensor_msgs/msg/CameraInfo')
    msg.k = np.zeros(9)
    with pytest.raises(MessageError, match='uncalibrated'):
        cv.camera_info_from_msg(msg)


def test_topic_names():
    assert names.pixel_point('left', 'hand') == 'camera/left/hand_px'
    assert names.visual_point('target') == 'visual/target'
    with pytest.raises(ValueError, match='object'):
        names.pixel_point('left', 'elbow')
    with pytest.raises(ValueError, match='camera'):
        names.image_raw('a/b')


# --- practice reports -----------------------------------------------------------------------

def _event(**kw):
    from softarm_msgs.practice import PracticeEvent
    base = dict(kind='iteration', task=3, iteration=7, delta=0.0123456789012345,
                delta_hat=0.01, reached=False, replayed=True, stamp_ns=123_456_789_012)
    return PracticeEvent(**{**base, **kw})


@pytest.mark.parametrize('kw', [{}, {'kind': 'started', 'iteration': 0, 'delta': float('inf')},
                                {'kind': 'outcome', 'reached': True, 'delta': 0.009},
                                {'kind': 'outcome', 'delta': float('inf'), 'replayed': False}])
def test_practice_report_round_trips_exactly(kw):
    event = _event(**kw)
    msg = cv.practice_to_msg(event)
    assert msg.name == cv.PRACTICE_STATUS == names.CEREBELLAR_PRACTICE
    assert [kv.key for kv in msg.values] == list(cv.PRACTICE_KEYS)
    assert msg.message == event.describe()
    assert cv.practice_from_msg(msg) == event
    decoded = cdr_roundtrip(msg, 'diagnostic_msgs/msg/DiagnosticStatus')
    assert {kv.key: kv.value for kv in decoded.values}['kind'] == event.kind


@given(delta=st.floats(0, 10, allow_nan=False), stamp=st.integers(0, 2**62),
       task=st.integers(1, 10**6), iteration=st.integers(0, 10**6))
@settings(max_examples=50, deadline=None)
def test_practice_report_round_trips_any_values(delta, stamp, task, iteration):
    event = _event(delta=delta, stamp_ns=stamp, task=task, iteration=iteration)
    assert cv.practice_from_msg(cv.practice_to_msg(event)) == event


def test_practice_report_level_warns_only_on_a_failed_outcome():
    from diagnostic_msgs.msg import DiagnosticStatus
    assert cv.practice_to_msg(_event(kind='outcome', reached=False)).level == DiagnosticStatus.WARN
    assert cv.practice_to_msg(_event(kind='outcome', reached=True)).level == DiagnosticStatus.OK
    assert cv.practice_to_msg(_event()).level == DiagnosticStatus.OK


@pytest.mark.parametrize('kw, match', [
    ({'kind': 'begun'}, 'practice.kind'), ({'task': 0}, 'practice.task'),
    ({'iteration': -1}, 'practice.iteration'), ({'delta': float('nan')}, 'practice.delta'),
    ({'delta': -0.1}, 'practice.delta'), ({'delta_hat': 1.5}, 'practice.delta_hat'),
    ({'stamp_ns': -5}, 'practice.stamp_ns')])
def test_practice_report_to_msg_refuses_bad_fields(kw, match):
    with pytest.raises(MessageError, match=match):
        cv.practice_to_msg(_event(**kw))


def _with(msg, key, value=None, drop=False, twice=False):
    from diagnostic_msgs.msg import KeyValue
    values = [kv for kv in msg.values if not (drop and kv.key == key)]
    if value is not None:
        values = [KeyValue(key=kv.key, value=value) if kv.key == key else kv for kv in values]
    if twice:
        values.append(KeyValue(key=key, value='1'))
    msg.values = values
    return msg


@pytest.mark.parametrize('edit, match', [
    (lambda m: _with(m, 'task', drop=True), r"missing key\(s\) \['task'\]"),
    (lambda m: _with(m, 'task', twice=True), 'practice.task: given twice'),
    (lambda m: _with(m, 'iteration', '7.5'), 'practice.iteration'),
    (lambda m: _with(m, 'delta', 'far'), 'practice.delta'),
    (lambda m: _with(m, 'delta', 'nan'), 'practice.delta'),
    (lambda m: _with(m, 'reached', 'yes'), 'practice.reached'),
    (lambda m: _with(m, 'kind', 'done'), 'practice.kind'),
])
def test_practice_report_from_msg_names_what_is_wrong(edit, match):
    with pytest.raises(MessageError, match=match):
        cv.practice_from_msg(edit(cv.practice_to_msg(_event())))


def test_practice_report_from_another_status_is_refused():
    msg = cv.practice_to_msg(_event())
    msg.name = 'softarm_sim'
    with pytest.raises(MessageError, match='status name'):
        cv.practice_from_msg(msg)


def test_reach_report_round_trips_and_validates():
    from diagnostic_msgs.msg import DiagnosticStatus

    from softarm_msgs.reach import ReachEvent
    event = ReachEvent(reach=3, corrections=2, error=0.0123456789, started_ns=40, stamp_ns=42)
    msg = cv.reach_to_msg(event)
    assert msg.name == cv.REACH_STATUS == names.SOFM_REACH
    assert [kv.key for kv in msg.values] == ['reach', 'corrections', 'error', 'started_ns', 'stamp_ns']
    assert cv.reach_from_msg(msg) == event and msg.level == DiagnosticStatus.OK
    blind = ReachEvent(reach=1, corrections=0, error=float('inf'), started_ns=0, stamp_ns=0)
    assert cv.reach_from_msg(cv.reach_to_msg(blind)) == blind
    assert cv.reach_to_msg(blind).level == DiagnosticStatus.WARN
    for bad, match in (({'reach': 0}, 'reach.reach'), ({'error': float('nan')}, 'reach.error'),
                       ({'corrections': -1}, 'reach.corrections'), ({'stamp_ns': 39}, 'before')):
        with pytest.raises(MessageError, match=match):
            cv.reach_to_msg(ReachEvent(**{**vars(event), **bad}))
    msg.values[1].value = 'two'
    with pytest.raises(MessageError, match=r"reach.corrections: 'two' is not an integer"):
        cv.reach_from_msg(msg)
    msg.name = 'other'
    with pytest.raises(MessageError, match='status name'):
        cv.reach_from_msg(msg)


def test_babble_step_report_round_trips_and_validates():
    from diagnostic_msgs.msg import DiagnosticStatus

    from softarm_msgs.babble import BabbleStepEvent, format_view
    view = {'left': (312.40000000000003, 200.125), 'right_2': (0.1, 479.9)}
    event = BabbleStepEvent(step=12, stamp_ns=3_400_000_001, learned=True, timed_out=False,
                            view=format_view(view))
    msg = cv.babble_step_to_msg(event)
    assert msg.name == cv.BABBLE_STEP_STATUS == names.SOFM_BABBLE_STEP
    assert [kv.key for kv in msg.values] == ['step', 'stamp_ns', 'learned', 'timed_out', 'view']
    assert cv.babble_step_from_msg(msg) == event and msg.level == DiagnosticStatus.OK
    assert cv.babble_step_from_msg(msg).pixels() == view          # exactly
    skipped = BabbleStepEvent(step=1, stamp_ns=0, learned=False, timed_out=True)
    assert cv.babble_step_from_msg(cv.babble_step_to_msg(skipped)) == skipped
    assert skipped.pixels() == {}
    assert cv.babble_step_to_msg(skipped).level == DiagnosticStatus.WARN
    for bad, match in (({'step': 0}, 'babble_step.step'), ({'stamp_ns': -1}, 'stamp_ns'),
                       ({'stamp_ns': 0}, 'no view'), ({'view': ''}, 'view: empty'),
                       ({'view': 'left:1,2 left:3,4'}, 'given twice'),
                       ({'view': 'left:1'}, 'not cam:u,v'), ({'view': ':1,2'}, 'name missing'),
                       ({'view': 'left:nan,2'}, 'finite'), ({'view': 'le-ft:1,2'}, 'identifier')):
        with pytest.raises(MessageError, match=match):
            cv.babble_step_to_msg(BabbleStepEvent(**{**vars(event), **bad}))
    msg.values[2].value = 'yes'
    with pytest.raises(MessageError, match=r"babble_step.learned: 'yes' is not true or false"):
        cv.babble_step_from_msg(msg)


def test_lattice_round_trip_and_bad_layouts():
    grid = np.random.default_rng(0).uniform(0, 640, (4, 3, 2))
    msg = cv.lattice_to_msg(grid)
    assert [(d.label, d.size) for d in msg.layout.dim] == [('lattice', 4), ('lattice', 3), ('uv', 2)]
    np.testing.assert_array_equal(cv.lattice_from_msg(msg), grid)
    with pytest.raises(MessageError, match='lattice'):
        cv.lattice_to_msg(np.zeros((4, 3)))
    bad = cv.lattice_to_msg(grid)
    bad.layout.dim[-1].label = 'xy'
    with pytest.raises(MessageError, match='expected'):
        cv.lattice_from_msg(bad)
    short = cv.lattice_to_msg(grid)
    short.data = short.data[:-1]
    with pytest.raises(MessageError, match='shape'):
        cv.lattice_from_msg(short)
