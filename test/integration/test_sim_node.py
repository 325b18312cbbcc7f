"""The softarm_sim node over real DDS: topics, rates, services, bad commands."""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped, PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Empty, Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import Trigger

from softarm_control.ros.graph_probe import GraphTimeout
from softarm_control.ros.runtime import qos_profile
from softarm_core.paths import arm_config
from softarm_core.urdf import parse_urdf
from softarm_msgs import convert, names, qos

pytestmark = pytest.mark.integration


def _start(ros_graph, arm, *params):
    args = ['softarm_sim', '--ros-args', '--params-file', str(arm_config(arm))]
    for p in params:
        args += ['-p', p]   # plain, as users type it: wins over the file's section too
    ros_graph.start(*args, name='softarm_sim')
    ros_graph.wait_for_topics([names.JOINT_STATES, names.CLOCK, names.sim_point('hand')],
                              timeout=30)


def _collect_many(probe, topics, duration):
    """{topic: [(t, msg)]} received in parallel for `duration` s."""
    got = {topic: [] for topic in topics}
    subs = [probe.node.create_subscription(
        msg_type, topic, lambda m, topic=topic: got[topic].append((time.monotonic(), m)),
        qos_profile(spec)) for topic, (msg_type, spec) in topics.items()]
    time.sleep(duration)
    for sub in subs:
        probe.node.destroy_subscription(sub)
    return got


def _positions(probe):
    msg = probe.wait_for_message(names.JOINT_STATES, JointState, timeout=30)
    return np.array(msg.position)


def _wait_positions(probe, predicate, timeout=30.0):
    """Joint positions once they satisfy `predicate` and the arm is at rest. One subscription
    for the whole wait (`wait_for_message`'s condition): one made per look has to be matched
    anew each time (a fresh-clone suite once had such a look get no joint_states for 30 s)."""
    last: list[np.ndarray] = []

    def at_rest(msg: JointState) -> bool:
        q, v = np.array(msg.position), np.array(msg.velocity)
        last[:] = [q]
        return predicate(q) and np.abs(v).max() < 1e-3

    try:
        msg = probe.wait_for_message(names.JOINT_STATES, JointState, timeout=timeout,
                                     condition=at_rest)
    except GraphTimeout:
        if not last:
            raise AssertionError(f'no joint_states within {timeout:.0f} s') from None
        raise AssertionError('joint positions never satisfied the condition at rest '
                             f'(last {last[0]})') from None
    return np.array(msg.position)


def test_planar_node_topics_rates_services_and_bad_commands(ros_graph):
    _start(ros_graph, 'planar', 'camera_rate_hz:=10.0')
    probe = ros_graph.probe
    ros_graph.wait_for_topics([names.image_raw('overhead'), names.camera_info('overhead'),
                               names.camera_pose("overhead"), names.DIAGNOSTICS], timeout=30)
    topics = {
        names.JOINT_STATES: (JointState, qos.STATE),
        names.sim_point('hand'): (PointStamped, qos.STATE),
        names.CLOCK: (Clock, qos.CLOCK),
    }
    got = _collect_many(probe, topics, 2.0)
    js = got[names.JOINT_STATES]
    assert len(js) > 10, f'{len(js)} joint_states in 2 s'
    # The rate is per simulated second (joint_state_rate_hz 250: a state every 4 ms of sim
    # time; a subscriber lagging on a loaded machine may miss a few of a keep-last history);
    # the wall-clock rate depends on the machine's load and is a benchmark figure
    # (bench/sim.py), only printed here.
    sim_steps = np.diff([convert.stamp_to_ns(m.header.stamp) for _, m in js])
    assert (sim_steps > 0).all() and (sim_steps % 4_000_000 == 0).all(), sorted(set(sim_steps))
    assert np.median(sim_steps) == 4_000_000, sorted(set(sim_steps))
    print(f'joint_states at {(len(js) - 1) / (js[-1][0] - js[0][0]):.0f} Hz wall clock')
    assert list(js[0][1].name) == ['shoulder', 'elbow', 'wrist']
    js_stamps = {convert.stamp_to_ns(m.header.stamp) for _, m in js}
    hand_stamps = {convert.stamp_to_ns(m.header.stamp) for _, m in got[names.sim_point('hand')]}
    assert len(js_stamps & hand_stamps) >= 0.9 * len(js_stamps)   # ground truth, same stamps
    assert got[names.CLOCK], 'no clock'
    # images flow (best effort: a loaded machine may drop some, so no rate is asserted here;
    # bench_sim measures the rendering rate)
    image = probe.wait_for_message(names.image_raw('overhead'), Image, qos=qos.IMAGE, timeout=30)
    rgb = convert.image_from_msg(image)
    assert rgb.shape == (480, 640, 3)
    assert image.header.frame_id == names.optical_frame('overhead')
    assert convert.stamp_to_ns(image.header.stamp) % 4_000_000 == 0   # a state's stamp
    info = probe.wait_for_message(names.camera_info('overhead'), CameraInfo, qos=qos.IMAGE)
    k, _d, w, h = convert.camera_info_from_msg(info)
    assert (w, h) == (640, 480) and k[0, 0] > 0
    pose = probe.wait_for_message(names.camera_pose('overhead'), PoseStamped, qos=qos.LATCHED)
    position, rotation = convert.pose_from_msg(pose)
    assert position[2] > 1.0 and rotation[2, 2] < -0.99            # overhead, looking down
    # the URDF, latched (a late subscriber gets it, as robot_state_publisher would)
    urdf = parse_urdf(probe.wait_for_message(names.ROBOT_DESCRIPTION, String,
                                             qos=qos.LATCHED).data)
    assert set(urdf.joint_names) == set(js[0][1].name)
    assert 'overhead_optical' in urdf.links

    # a good joint command moves the arm
    cmd = probe.publisher(names.JOINT_COMMAND, Float64MultiArray, qos.COMMAND)
    probe.wait_for_subscribers(names.JOINT_COMMAND)
    cmd.publish(convert.motor_to_msg(np.array([0.9, 0.2, 0.5])))
    _wait_positions(probe, lambda q: abs(q[0] - (-1.5708 + 0.9 * 3.1416)) < 0.02)
    # ... and so does one as a ROS user types it (plain data, empty layout, like
    # forward_command_controller): `ros2 topic pub /joint_command ... "{data: [0.8, 0.2, 0.7]}"`
    cmd.publish(Float64MultiArray(data=[0.8, 0.2, 0.7]))
    q = _wait_positions(probe, lambda q: abs(q[0] - (-1.5708 + 0.8 * 3.1416)) < 0.02)

    # bad commands (wrong length, NaN, out of range; with our layout or plain) never reach
    # the physics
    bad_len = convert.motor_to_msg(np.array([0.1, 0.1]))
    nan = convert.motor_to_msg(np.array([0.1, 0.1, 0.1]))
    nan.data = [0.1, float('nan'), 0.1]
    out_of_range = convert.motor_to_msg(np.array([0.1, 0.1, 0.1]))
    out_of_range.data = [0.1, 1.5, 0.1]
    plain_len = Float64MultiArray(data=[0.1, 0.1])
    plain_nan = Float64MultiArray(data=[0.1, float('nan'), 0.1])
    for msg in (bad_len, nan, out_of_range, plain_len, plain_nan):
        cmd.publish(msg)
    time.sleep(1.0)
    np.testing.assert_allclose(_positions(probe), q, atol=2e-3)
    diag = probe.wait_for_message(
        names.DIAGNOSTICS, DiagnosticArray, qos=qos.DIAGNOSTICS, timeout=30,
        condition=lambda m: {kv.key: kv.value for kv in m.status[0].values}
        .get('commands_rejected') == '5')
    assert diag.status[0].level != DiagnosticStatus.ERROR   # WARN: slow on a loaded machine
    assert 'rejected joint_command' in ros_graph.log('softarm_sim')

    # services
    reply = probe.call(names.SIM_RANDOM_TARGET, Trigger)
    assert reply.success, reply.message
    placed = np.array([float(v) for v in reply.message.split()[-3:]])
    target = probe.wait_for_message(
        names.sim_point('target'), PointStamped,
        condition=lambda m: np.allclose(convert.point_from_msg(m)[0], placed, atol=1e-3))
    assert target.header.frame_id == names.WORLD_FRAME
    set_target = probe.publisher(names.SIM_SET_TARGET, PointStamped, qos.COMMAND)
    probe.wait_for_subscribers(names.SIM_SET_TARGET)
    set_target.publish(convert.point_to_msg(np.array([0.2, 0.3, 0.09]), 0, names.WORLD_FRAME))
    probe.wait_for_message(names.sim_point('target'), PointStamped,
                           condition=lambda m: np.allclose(convert.point_from_msg(m)[0],
                                                           [0.2, 0.3, 0.09]))
    before = convert.stamp_to_ns(probe.wait_for_message(names.CLOCK, Clock, qos=qos.CLOCK).clock)
    reply = probe.call(names.SIM_RESET, Trigger)
    assert reply.success
    _wait_positions(probe, lambda q: np.allclose(q, [0.0, 1.3, 0.0], atol=0.02))
    after = convert.stamp_to_ns(probe.wait_for_message(names.CLOCK, Clock, qos=qos.CLOCK).clock)
    assert after > before                                          # sim time never jumps back
    ros_graph.assert_alive()


def test_softarm_node_takes_pressures_and_rejects_bad_layouts(ros_graph):
    _start(ros_graph, 'softarm', 'publish_cameras:=false')
    probe = ros_graph.probe
    js = probe.wait_for_message(names.JOINT_STATES, JointState)
    assert list(js.name) == ['shoulder_yaw', 'shoulder_pitch', 'elbow', 'wrist_pitch',
                             'wrist_roll']
    cmd = probe.publisher(names.PRESSURE_COMMAND, Float64MultiArray, qos.COMMAND)
    probe.wait_for_subscribers(names.PRESSURE_COMMAND)
    # a 4x2 layout, an over-limit pressure and a wrong label: all rejected
    cmd.publish(convert.pressures_to_msg(np.full((4, 2), 200.0)))
    over = np.full((5, 2), 200.0)
    over[0, 0] = 900.0
    cmd.publish(convert.pressures_to_msg(over))
    mislabeled = convert.pressures_to_msg(np.full((5, 2), 200.0))
    mislabeled.layout.dim[1] = MultiArrayDimension(label='side', size=2, stride=2)
    cmd.publish(mislabeled)
    # plain data (empty layout) of the wrong length, and with a NaN
    cmd.publish(Float64MultiArray(data=[200.0] * 9))
    cmd.publish(Float64MultiArray(data=[200.0] * 9 + [float('nan')]))
    time.sleep(1.0)
    q0 = _positions(probe)
    assert abs(q0[0]) < 0.02                                       # yaw still centred
    probe.wait_for_message(
        names.DIAGNOSTICS, DiagnosticArray, qos=qos.DIAGNOSTICS, timeout=30,
        condition=lambda m: {kv.key: kv.value for kv in m.status[0].values}
        .get('commands_rejected') == '5')
    # one warning per topic and throttle period, naming what is wrong
    assert 'rejected pressure_command' in ros_graph.log('softarm_sim')
    assert "contradicts the expected [('joint', 5), ('chamber', 2)]" in ros_graph.log('softarm_sim')
    # a good command: yaw agonist up, antagonist down -> positive yaw
    good = np.full((5, 2), 200.0)
    good[0] = [320.0, 80.0]
    cmd.publish(convert.pressures_to_msg(good))
    _wait_positions(probe, lambda q: q[0] > 0.3)
    # the same as plain data in kPa, row-major (joint, chamber), mirrored: negative yaw
    mirrored = good[:, ::-1]
    cmd.publish(Float64MultiArray(data=mirrored.ravel().tolist()))
    _wait_positions(probe, lambda q: q[0] < -0.3)
    ros_graph.assert_alive()


def test_ctrl_c_stops_the_node_cleanly_while_it_runs_flat_out(ros_graph):
    # speed_factor 0: the physics thread publishes continuously while rclpy shuts down
    _start(ros_graph, 'planar', 'speed_factor:=0.0')
    ros_graph.probe.wait_for_message(names.JOINT_STATES, JointState)
    t0 = time.monotonic()
    code = ros_graph.stop('softarm_sim', timeout=8.0)     # SIGINT, SIGKILL after 8 s
    assert code == 0, ros_graph.log('softarm_sim')
    assert time.monotonic() - t0 < 5.0


class _SimTimeCommander:
    """A consumer that waits on /clock, as the corrector and the experiment do: a node with
    use_sim_time whose sim-time timer sends the command a capture waits for."""

    def __init__(self, probe, delay_s: float, motor: np.ndarray) -> None:
        import threading

        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        self.node = Node('sim_time_commander', context=probe.context,
                         parameter_overrides=[Parameter('use_sim_time', value=True)])
        self._pub = self.node.create_publisher(Float64MultiArray, names.JOINT_COMMAND,
                                               qos_profile(qos.COMMAND))
        self.ticks = 0
        self._delay_ticks = int(round(delay_s / 0.01))
        self._fire_at: int | None = None
        self._motor = motor
        self.node.create_timer(0.01, self._tick)      # sim time
        self._executor = SingleThreadedExecutor(context=probe.context)
        self._executor.add_node(self.node)
        self._thread = threading.Thread(target=self._executor.spin, daemon=True)
        self._thread.start()

    def arm(self) -> None:
        """Send the command delay_s of simulated time from now."""
        self._fire_at = self.ticks + self._delay_ticks

    def _tick(self) -> None:
        self.ticks += 1
        if self.ticks == self._fire_at:
            self._pub.publish(convert.motor_to_msg(self._motor))

    def close(self) -> None:
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()


def _watch_frames(probe) -> tuple[list[int], dict[int, JointState], list]:
    """The overhead camera's frame stamps and the joint states by stamp, as they come (and
    the subscriptions, to destroy)."""
    frames: list[int] = []
    states: dict[int, JointState] = {}
    subs = [probe.node.create_subscription(
                Image, names.image_raw('overhead'),
                lambda m: frames.append(convert.stamp_to_ns(m.header.stamp)),
                qos_profile(qos.IMAGE)),
            probe.node.create_subscription(
                JointState, names.JOINT_STATES,
                lambda m: states.__setitem__(convert.stamp_to_ns(m.header.stamp), m),
                qos_profile(qos.STATE))]
    return frames, states, subs


def _frame_at(frames: list[int], states: dict[int, JointState], since: int, joint0: float,
              timeout: float = 30.0) -> int | None:
    """The stamp of the first frame after frames[:since] whose joint state has the first
    joint at `joint0` (rad, within 0.02), waiting up to `timeout` s for it; None if none."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for stamp in frames[since:]:
            js = states.get(stamp)
            if js is not None and abs(js.position[0] - joint0) < 0.02:
                return stamp
        time.sleep(0.05)
    return None


def test_lock_step_capture_waits_for_a_command_sent_on_sim_time_without_deadlock(ros_graph):
    # speed_factor 0: lock-step cameras. A capture is requested first; the command it waits
    # for comes from a sim-time timer (0.3 s of simulated time later). The simulator must
    # keep the clock going meanwhile (it never waits on a consumer), then capture the arm
    # at rest where the command took it, then go back to periodic frames.
    _start(ros_graph, 'planar', 'speed_factor:=0.0')
    probe = ros_graph.probe
    ros_graph.wait_for_topics([names.image_raw("overhead")], timeout=30)
    frames, states, subs = _watch_frames(probe)
    deadline = time.monotonic() + 20
    while len(frames) < 3 and time.monotonic() < deadline:     # periodic frames at rest
        time.sleep(0.05)
    assert len(frames) >= 3, 'no periodic frames at speed_factor 0'
    trigger = probe.publisher(names.CAMERA_TRIGGER, Empty, qos.COMMAND)
    probe.wait_for_subscribers(names.CAMERA_TRIGGER)
    motor = np.array([0.9, 0.2, 0.5])
    commander = _SimTimeCommander(probe, 0.3, motor)
    try:
        deadline = time.monotonic() + 10
        while commander.ticks < 5 and time.monotonic() < deadline:   # it follows /clock
            time.sleep(0.02)
        before = len(frames)
        trigger.publish(Empty())         # first the trigger, then (on sim time) the command
        commander.arm()
        captured = _frame_at(frames, states, before, -1.5708 + 0.9 * 3.1416)
        assert captured is not None, 'no frame of the commanded posture at rest'
        assert np.abs(np.array(states[captured].velocity)).max() < 0.02
        ticks = commander.ticks
        n = len(frames)
        deadline = time.monotonic() + 20
        while (len(frames) < n + 3 or commander.ticks <= ticks) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(frames) >= n + 3, 'periodic frames did not resume after the capture'
        assert commander.ticks > ticks, 'the sim-time timer stopped'
    finally:
        commander.close()
        for sub in subs:
            probe.node.destroy_subscription(sub)
    ros_graph.assert_alive()


def test_a_settle_skip_shows_no_frame_of_the_settling_arm_then_frames_resume(ros_graph):
    # camera/skip_settle before a command (the corrector's rests): no frame while the arm
    # settles, the first one of the arm at rest where the command took it, then periodic
    # frames again without another request.
    _start(ros_graph, 'planar', 'speed_factor:=0.0')
    probe = ros_graph.probe
    ros_graph.wait_for_topics([names.image_raw("overhead")], timeout=30)
    frames, states, subs = _watch_frames(probe)
    try:
        deadline = time.monotonic() + 20
        while len(frames) < 3 and time.monotonic() < deadline:     # periodic frames at rest
            time.sleep(0.05)
        assert len(frames) >= 3, 'no periodic frames at speed_factor 0'
        skip = probe.publisher(names.CAMERA_SKIP_SETTLE, Empty, qos.COMMAND)
        command = probe.publisher(names.JOINT_COMMAND, Float64MultiArray, qos.COMMAND)
        probe.wait_for_subscribers(names.CAMERA_SKIP_SETTLE)
        probe.wait_for_subscribers(names.JOINT_COMMAND)
        before = len(frames)
        skip.publish(Empty())
        time.sleep(0.2)                  # the skip first (it waits for the command)
        command.publish(convert.motor_to_msg(np.array([0.9, 0.2, 0.5])))
        at_goal = _frame_at(frames, states, before, -1.5708 + 0.9 * 3.1416)
        assert at_goal is not None, 'no frame of the commanded posture at rest'
        n = len(frames)
        deadline = time.monotonic() + 20
        while len(frames) < n + 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(frames) >= n + 3, 'periodic frames did not resume after the settle'
        shown = [states[s] for s in frames[before:] if s <= at_goal and s in states]
        assert shown and all(np.abs(np.array(js.velocity)).max() < 0.02 for js in shown), \
            [np.abs(np.array(js.velocity)).max() for js in shown]
    finally:
        for sub in subs:
            probe.node.destroy_subscription(sub)
    ros_graph.assert_alive()
