"""The cerebellar_corrector node as a real process over DDS.

With the probe playing arm and cameras: pass-through when disabled (V_s unchanged on
joint_command), practice when enabled (the published commands leave V_s, and the reports on
cerebellar_corrector/practice say: task started, each iteration with its observed delta, the
outcome). With the simulator: V_s passes through to the arm's posture.
"""

import threading
import time

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped, PoseStamped
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from sensor_msgs.msg import CameraInfo, JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from helpers.ros_graph import RosGraph
from softarm_control.learning.movement import ServoPostureCommand
from softarm_control.ros.runtime import qos_profile
from softarm_core.paths import arm_config
from softarm_msgs import convert, names, qos
from softarm_sim.arms import model_path

pytestmark = pytest.mark.integration

JOINTS = ('shoulder', 'elbow', 'wrist')
V_S = np.array([0.2, 0.4, 0.6])


def _start(ros_graph: RosGraph, enabled: bool, extent_px: float = 400.0,
           max_iterations: int = 100):
    # node-specific keys of a params file win over -p, so the overrides go in a file
    tree = yaml.safe_load(arm_config('planar').read_text())
    params = tree['cerebellar_corrector']['ros__parameters']
    params.update(enabled=enabled, workspace_extent_px=extent_px, max_iterations=max_iterations)
    params['movement']['duration_s'] = 0.2
    path = ros_graph.log_dir / 'planar.yaml'
    path.write_text(yaml.safe_dump(tree))
    ros_graph.start('cerebellar_corrector', '--ros-args', '--params-file', str(path),
                    name='corrector')
    probe = ros_graph.probe
    probe.wait_for_subscribers(names.MOTOR_COMMAND, timeout=30)
    return probe


class FakeArmAndCamera:
    """Publishes camera_info, pose, joint_states at rest, and target/hand/wrist pixels."""

    def __init__(self, probe) -> None:
        self.probe = probe
        self.pubs = {
            'info': probe.publisher(names.camera_info('overhead'), CameraInfo, qos.IMAGE),
            'pose': probe.publisher(names.camera_pose('overhead'), PoseStamped, qos.LATCHED),
            'joints': probe.publisher(names.JOINT_STATES, JointState),
            **{o: probe.publisher(names.pixel_point('overhead', o), PointStamped)
               for o in names.OBJECTS}}
        k = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
        self.info = convert.camera_info_to_msg(k, 640, 480, 0, 'overhead_optical')
        down = np.array([[1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])   # looking down at the plane
        self.pose = convert.pose_to_msg(np.array([0, 0, 1.6]), down, 0)
        self.pixels = {'target': (400.0, 300.0), 'hand': (200.0, 200.0), 'wrist': (230.0, 150.0)}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        self.pubs['pose'].publish(self.pose)
        while not self._stop.is_set():
            stamp = time.time_ns()   # the graph's clock (the node runs without sim time), as a camera stamps
            self.pubs['info'].publish(self.info)
            self.pubs['joints'].publish(convert.joint_state_to_msg(
                JOINTS, np.array([0.1, 0.5, 0.2]), np.zeros(3), stamp))
            for obj, uv in self.pixels.items():
                self.pubs[obj].publish(
                    convert.point_to_msg(np.array(uv), stamp, 'overhead_optical'))
            time.sleep(0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2)


def _commands(probe, duration: float, until=None) -> list[np.ndarray]:
    """joint_command for `duration` s; with `until` (called with no argument), until it is
    true and a command other than V_s came, `duration` the bound."""
    def done(got) -> bool:
        return until() and any(not np.allclose(m.data, V_S) for _, m in got)
    got = probe.collect(names.JOINT_COMMAND, Float64MultiArray, duration, qos.COMMAND,
                        until=None if until is None else done)
    return [convert.motor_from_msg(m, 3, 'joint_command') for _, m in got]


def _publish_v_s(probe, stop: threading.Event) -> threading.Thread:
    pub = probe.publisher(names.MOTOR_COMMAND, Float64MultiArray, qos.COMMAND)

    def loop():
        while not stop.is_set():
            pub.publish(convert.motor_to_msg(V_S))
            time.sleep(0.1)
    t = threading.Thread(target=loop, daemon=True)
    t.start()
    return t


def test_disabled_passes_v_s_through_unchanged(ros_graph: RosGraph):
    probe = _start(ros_graph, enabled=False)
    fake = FakeArmAndCamera(probe)
    stop = threading.Event()
    _publish_v_s(probe, stop)
    try:
        commands = _commands(probe, 3.0)
    finally:
        stop.set()
        fake.close()
    assert commands, f'no joint_command\n{ros_graph.logs()}'
    for c in commands:
        np.testing.assert_array_equal(c, V_S)


def test_last_command_is_held_for_the_drive_watchdog(ros_graph: RosGraph):
    """One V_s, then silence: the corrector repeats it (hold_rate_hz, 20 Hz by default), so
    a servo bridge's 200 ms watchdog does not vent an arm that is simply holding still."""
    probe = _start(ros_graph, enabled=False)
    pub = probe.publisher(names.MOTOR_COMMAND, Float64MultiArray, qos.COMMAND)
    pub.publish(convert.motor_to_msg(V_S))
    probe.wait_for_message(names.JOINT_COMMAND, Float64MultiArray, timeout=10, qos=qos.COMMAND)
    got = probe.collect(names.JOINT_COMMAND, Float64MultiArray, 2.0, qos.COMMAND)
    assert len(got) >= 10, f'{len(got)} commands in 2 s without input\n{ros_graph.logs()}'
    gaps = np.diff([t for t, _ in got])
    assert np.median(gaps) < 0.2
    for _, m in got:
        np.testing.assert_array_equal(convert.motor_from_msg(m, 3, 'joint_command'), V_S)


def test_enabled_practises_reports_and_the_service_switches_it_off(ros_graph: RosGraph):
    """The fake hand never gets near the target: three practice iterations, then a failed
    outcome, each reported on cerebellar_corrector/practice; disabled, V_s passes again."""
    probe = _start(ros_graph, enabled=True, max_iterations=3)
    reports: list[DiagnosticStatus] = []
    probe.node.create_subscription(DiagnosticStatus, names.CEREBELLAR_PRACTICE, reports.append,
                                   qos_profile(qos.EVENTS))
    deadline = time.monotonic() + 30
    while probe.node.count_publishers(names.CEREBELLAR_PRACTICE) < 1:
        assert time.monotonic() < deadline, f'no practice publisher\n{ros_graph.logs()}'
        time.sleep(0.05)
    fake = FakeArmAndCamera(probe)
    stop = threading.Event()
    _publish_v_s(probe, stop)
    try:
        # until the outcome is reported (three iterations and the outcome took about 4 s here)
        commands = _commands(probe, 60.0, until=lambda: any(
            convert.practice_from_msg(m).kind == 'outcome' for m in list(reports)))
        assert commands, f'no joint_command\n{ros_graph.logs()}'
        corrected = [c for c in commands if not np.allclose(c, V_S)]
        assert corrected, f'every command was V_s\n{ros_graph.logs()}'
        resp = probe.call(names.CEREBELLAR_ENABLE, SetBool, SetBool.Request(data=False))
        assert resp.success
        time.sleep(0.5)
        after = _commands(probe, 2.0)
    finally:
        stop.set()
        fake.close()
    assert after, ros_graph.logs()
    for c in after:
        np.testing.assert_array_equal(c, V_S)
    events = [convert.practice_from_msg(m) for m in list(reports)]
    assert [e.kind for e in events] == ['started', 'iteration', 'iteration', 'iteration',
                                        'outcome'], ros_graph.logs()
    assert [e.iteration for e in events] == [0, 1, 2, 3, 3]
    assert {e.task for e in events} == {1}
    # hand (200, 200) px, target (400, 300) px: about 56 % of the 400 px extent
    for e in events[1:]:
        assert 0.4 < e.delta < 0.7 and not e.reached, e
    end = events[-1]
    assert not end.reached and not end.replayed and end.delta_hat == 0.01
    assert reports[-1].level == DiagnosticStatus.WARN


def _set_extent(probe, value) -> SetParameters.Response:
    request = SetParameters.Request(parameters=[
        Parameter('workspace_extent_px', value=value).to_parameter_msg()])
    return probe.call('/cerebellar_corrector/set_parameters', SetParameters, request)


def test_the_workspace_extent_arrives_as_a_parameter_change(ros_graph: RosGraph):
    """Started without an extent (as in the demo, before babbling has measured it) the corrector
    passes V_s through; set as a parameter while it runs, the corrector practises (no
    restart), and a bad value is refused with the reason."""
    probe = _start(ros_graph, enabled=True, extent_px=0.0)
    fake = FakeArmAndCamera(probe)
    stop = threading.Event()
    _publish_v_s(probe, stop)
    try:
        before = _commands(probe, 2.0)
        assert before and all(np.array_equal(c, V_S) for c in before), ros_graph.logs()
        refused = _set_extent(probe, -5.0)
        assert not refused.results[0].successful
        assert 'workspace_extent_px' in refused.results[0].reason
        assert _set_extent(probe, 400.0).results[0].successful
        after = _commands(probe, 60.0, until=lambda: 'practice iteration' in
                          ros_graph.log('corrector'))
    finally:
        stop.set()
        fake.close()
    assert [c for c in after if not np.allclose(c, V_S)], f'no practice\n{ros_graph.logs()}'
    log = ros_graph.log('corrector')
    assert 'delta-hat reference now 400 px' in log and 'practice iteration' in log, log


def test_disabled_corrector_drives_the_simulated_arm_to_v_s(ros_graph: RosGraph):
    """The whole pass-through path with the simulator: motor_command -> corrector ->
    joint_command -> softarm_sim -> joint_states at V_s's posture."""
    tree = yaml.safe_load(arm_config('planar').read_text())
    tree['softarm_sim']['ros__parameters']['publish_cameras'] = False
    tree['cerebellar_corrector']['ros__parameters']['enabled'] = False
    path = ros_graph.log_dir / 'planar.yaml'
    path.write_text(yaml.safe_dump(tree))
    ros_graph.start('softarm_sim', '--ros-args', '--params-file', str(path), name='sim')
    ros_graph.start('cerebellar_corrector', '--ros-args', '--params-file', str(path),
                    name='corrector')
    probe = ros_graph.probe
    ros_graph.wait_for_topics([names.JOINT_STATES], timeout=60)
    probe.wait_for_subscribers(names.MOTOR_COMMAND, timeout=30)
    probe.wait_for_subscribers(names.JOINT_COMMAND, timeout=30)
    stop = threading.Event()
    _publish_v_s(probe, stop)
    servo = ServoPostureCommand.for_model(model_path('planar'), JOINTS)
    goal = servo.lo + V_S * (servo.hi - servo.lo)   # the posture V_s commands
    try:
        msg = probe.wait_for_message(
            names.JOINT_STATES, JointState, timeout=30,
            condition=lambda m: np.allclose(convert.joint_state_from_msg(m, JOINTS)[0], goal,
                                            atol=0.03))
    finally:
        stop.set()
    assert msg is not None, ros_graph.logs()
