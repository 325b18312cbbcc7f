"""The sofm_controller node over real DDS: sim + detector + controller (direct_output).

Babbling moves the simulated planar arm, the map learns from the detector's hand pixels,
save / load work, and in reach mode the node answers the target with V_s of the saved map.
"""

from __future__ import annotations

import re
import signal
import time

import numpy as np
import pytest
import yaml
from std_msgs.msg import Bool, Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from softarm_control.learning.babbling import BabbleSession
from softarm_control.learning.sofm import SensoryMotorMap
from softarm_control.ros.runtime import qos_profile
from softarm_core.paths import arm_config
from softarm_msgs import convert, names, qos

pytestmark = pytest.mark.integration


def _overrides(graph, node: str, params: dict) -> str:
    path = graph.log_dir / f'{node}_overrides.yaml'
    path.write_text(yaml.safe_dump({node: {'ros__parameters': params}}))
    return str(path)


def _motor_commands(probe, topic: str, n: int, timeout: float) -> list[np.ndarray]:
    got: list[np.ndarray] = []
    sub = probe.node.create_subscription(
        Float64MultiArray, topic, lambda m: got.append(convert.motor_from_msg(m, 3)),
        qos_profile(qos.COMMAND))
    deadline = time.monotonic() + timeout
    try:
        while len(got) < n and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        probe.node.destroy_subscription(sub)
    return got


def test_babble_save_load_reach_over_dds(ros_graph, tmp_path):
    map_file = tmp_path / 'map.npz'
    cfg = str(arm_config('planar'))
    ros_graph.start('softarm_sim', '--ros-args', '--params-file', cfg, name='softarm_sim')
    ros_graph.start('target_detector', '--ros-args', '--params-file', cfg,
                    '-p', 'use_sim_time:=true', name='target_detector')
    ros_graph.start('sofm_controller', '--ros-args', '--params-file', cfg, '--params-file',
                    _overrides(ros_graph, 'sofm_controller', {
                        'mode': 'babble', 'direct_output': True, 'map_file': str(map_file),
                        'progress_every': 2, 'use_sim_time': True,
                        'map': {'lattice': [4, 4], 'steps': 20}}),
                    name='sofm_controller')
    ros_graph.wait_for_topics([names.MOTOR_COMMAND, names.JOINT_COMMAND,
                               names.pixel_point('overhead', 'hand')], timeout=60)
    probe = ros_graph.probe

    # babbling: distinct random commands, each also sent to the arm, which follows them
    commands = _motor_commands(probe, names.JOINT_COMMAND, 3, timeout=60)
    assert len(commands) == 3, ros_graph.logs()
    assert all(np.ptp(np.array(commands), axis=0) > 0)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        learned = re.findall(r'babbling: (\d+) steps, (\d+) updates', ros_graph.log('sofm_controller'))
        if learned and int(learned[-1][1]) >= 2:
            break
        time.sleep(0.2)
    else:
        raise AssertionError(f'no babbling progress\n{ros_graph.logs()}')
    # the simulator subscribes camera/trigger: each step learned from a capture at rest
    assert 'triggered: the simulator counts them' in ros_graph.log('sofm_controller')

    # the mode, latched (a late subscriber gets it): babbling
    mode = probe.wait_for_message(names.SOFM_BABBLING, Bool, timeout=10, qos=qos.LATCHED)
    assert mode is not None and mode.data is True

    # no new map while babbling: a clear refusal, and babbling goes on
    refused = probe.call(names.SOFM_NEW_MAP, Trigger, timeout=10)
    assert not refused.success and 'babbling' in refused.message, refused.message

    # reach mode (learning stops), save: the answers to the target come from the saved map
    reply = probe.call(names.SOFM_SET_BABBLE, SetBool, SetBool.Request(data=False), timeout=10)
    assert reply.success and 'reach' in reply.message
    mode = probe.wait_for_message(names.SOFM_BABBLING, Bool, timeout=10, qos=qos.LATCHED)
    assert mode is not None and mode.data is False
    saved = probe.call(names.SOFM_SAVE, Trigger, timeout=10)
    assert saved.success, saved.message
    smap = SensoryMotorMap.load(map_file, arm='planar')
    assert smap.shape == (4, 4) and smap.t >= 2
    placed = probe.call(names.SIM_RANDOM_TARGET, Trigger, timeout=10)
    assert placed.success, placed.message
    time.sleep(1.0)     # answers to the old target position drain
    answers = _motor_commands(probe, names.MOTOR_COMMAND, 3, timeout=30)
    assert len(answers) == 3, ros_graph.logs()
    # each answer is V_s of a neuron of the saved map (not a random babbling command); the
    # winner may change between frames as the moving arm occludes part of the target ring
    for answer in answers:
        assert min(np.abs(smap.motors - answer).max(axis=1)) < 1e-9, answer

    loaded = probe.call(names.SOFM_LOAD, Trigger, timeout=10)
    assert loaded.success and '4x4' in loaded.message, loaded.message
    map_file.write_bytes(b'broken')
    bad = probe.call(names.SOFM_LOAD, Trigger, timeout=10)
    assert not bad.success and 'not a map file' in bad.message
    # a fresh, untrained map (the experiment's baseline): nothing learned, as saved
    fresh = probe.call(names.SOFM_NEW_MAP, Trigger, timeout=10)
    assert fresh.success and '0 steps learned' in fresh.message, fresh.message
    saved = probe.call(names.SOFM_SAVE, Trigger, timeout=10)
    assert saved.success, saved.message
    assert SensoryMotorMap.load(map_file, arm='planar').t == 0
    ros_graph.assert_alive()


def _saved_session(map_file, at_least: int, timeout: float, graph) -> BabbleSession:
    """The babbling session in map_file once it holds >= at_least steps (autosaves)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        graph.assert_alive()
        if map_file.is_file():
            session = BabbleSession.from_map(SensoryMotorMap.load(map_file, arm='planar'), 0)
            if session.counts.steps >= at_least:
                return session
        time.sleep(0.2)
    raise AssertionError(f'no autosave with {at_least} steps in {timeout:.0f} s\n{graph.logs()}')


def test_a_killed_controller_resumes_babbling_from_its_autosave(ros_graph, tmp_path):
    """SIGKILL mid-babbling, restart with the same parameters: the node loads the autosave
    and babbles on with the commands the saved random stream gives, counting on. Without
    the camera trigger (as with a real camera): the node's own settle detection."""
    map_file = tmp_path / 'map.npz'
    cfg = str(arm_config('planar'))
    params = _overrides(ros_graph, 'sofm_controller', {
        'use_trigger': False,
        'mode': 'babble', 'direct_output': True, 'map_file': str(map_file), 'autosave_every': 3,
        'progress_every': 1, 'use_sim_time': True, 'map': {'lattice': [4, 4], 'steps': 40}})
    ros_graph.start('softarm_sim', '--ros-args', '--params-file', cfg, name='softarm_sim')
    ros_graph.start('target_detector', '--ros-args', '--params-file', cfg,
                    '-p', 'use_sim_time:=true', name='target_detector')
    ros_graph.start('sofm_controller', '--ros-args', '--params-file', cfg, '--params-file',
                    params, name='sofm_controller')
    saved = _saved_session(map_file, 3, 90, ros_graph)
    ros_graph.stop('sofm_controller', sig=signal.SIGKILL)
    saved = BabbleSession.from_map(SensoryMotorMap.load(map_file, arm='planar'), 0)  # the last
    n = saved.counts.steps
    expected = np.array([saved.next_command(3) for _ in range(30)])

    got: list[np.ndarray] = []
    probe = ros_graph.probe
    sub = probe.node.create_subscription(
        Float64MultiArray, names.JOINT_COMMAND,
        lambda m: got.append(convert.motor_from_msg(m, 3)), qos_profile(qos.COMMAND))
    try:
        ros_graph.start('sofm_controller', '--ros-args', '--params-file', cfg, '--params-file',
                        params, name='sofm_controller_resumed')
        resumed = _saved_session(map_file, n + 3, 90, ros_graph)
        # the probe discovers the new process's publisher later than the simulator may (a
        # fresh-clone suite saw none of its first three commands): wait for three
        deadline = time.monotonic() + 60
        while len(got) < 3 and time.monotonic() < deadline:
            ros_graph.assert_alive()
            time.sleep(0.1)
    finally:
        probe.node.destroy_subscription(sub)
    log = ros_graph.log('sofm_controller_resumed')
    assert f'babbling continues at step {n} ' in log, log
    assert re.search(rf'babbling: {n + 1} steps', log), log
    assert resumed.counts.steps >= n + 3
    assert resumed.counts.updates >= 1 and 'triggered' not in log
    # The commands after the restart are the saved stream's, in order (the probe may miss the
    # first ones while discovery completes, never one in the middle). Random commands match
    # the stream to 1e-12 only if they are it; the log above pins where it continues.
    assert len(got) >= 3, ros_graph.logs()
    first = int(np.argmin(np.abs(expected - got[0]).max(axis=1)))
    assert first <= 10, (got[0], expected[:12])
    np.testing.assert_allclose(np.array(got[:3]), expected[first:first + 3], rtol=0, atol=1e-12)
    ros_graph.assert_alive()


def test_a_capture_without_the_hand_is_skipped_once_its_frames_came(ros_graph, tmp_path):
    """No detector: the simulator's captures come (camera_info of every camera), hand pixels
    never do. Each step is skipped `observe_timeout_s` after its frames came; with a trigger
    timeout of a minute, a skip can only come from the capture's frames. Lock-step, as the
    demo runs it: each capture's settle is not sat out in real time."""
    cfg = str(arm_config('planar'))
    ros_graph.start('softarm_sim', '--ros-args', '--params-file', cfg, '-p', 'speed_factor:=0.0',
                    name='softarm_sim')
    ros_graph.start('sofm_controller', '--ros-args', '--params-file', cfg, '--params-file',
                    _overrides(ros_graph, 'sofm_controller', {
                        'mode': 'babble', 'direct_output': True, 'progress_every': 1,
                        'use_sim_time': True, 'trigger_timeout_s': 60.0,
                        'observe_timeout_s': 0.3, 'map': {'lattice': [4, 4], 'steps': 20}}),
                    name='sofm_controller')
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        ros_graph.assert_alive()
        skipped = re.findall(r'babbling: (\d+) steps, (\d+) updates, hand unseen (\d+)',
                             ros_graph.log('sofm_controller'))
        if skipped and int(skipped[-1][2]) >= 3:
            break
        time.sleep(0.2)
    else:
        raise AssertionError(f'no step skipped after its capture\n{ros_graph.logs()}')
    steps, updates, unseen = map(int, skipped[-1])
    assert updates == 0 and unseen == steps
    assert 'triggered: the simulator counts them' in ros_graph.log('sofm_controller')
    ros_graph.assert_alive()


def test_babbling_ahead_learns_each_step_from_its_own_capture(ros_graph):
    """Babbling ahead (the next command goes out once the previous capture came, its pixels
    still to come): every step's report names the stamp of its own view, and the joint state
    of that stamp is the rest its own command took the arm to, not the next one's."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from sensor_msgs.msg import JointState

    from softarm_sim.arms import make_arm

    cfg = str(arm_config('planar'))
    ros_graph.start('softarm_sim', '--ros-args', '--params-file', cfg,
                    '-p', 'speed_factor:=0.0', name='softarm_sim')
    ros_graph.start('target_detector', '--ros-args', '--params-file', cfg,
                    '-p', 'use_sim_time:=true', name='target_detector')
    ros_graph.start('sofm_controller', '--ros-args', '--params-file', cfg, '--params-file',
                    _overrides(ros_graph, 'sofm_controller', {
                        'mode': 'reach', 'direct_output': True, 'use_sim_time': True,
                        'babble_ahead': True, 'map': {'lattice': [4, 4], 'steps': 20}}),
                    name='sofm_controller')
    ros_graph.wait_for_topics([names.JOINT_COMMAND, names.SOFM_BABBLE_STEP,
                               names.pixel_point('overhead', 'hand')], timeout=60)
    probe = ros_graph.probe
    commands: list[np.ndarray] = []
    states: dict[int, np.ndarray] = {}
    reports = []
    subs = [
        probe.node.create_subscription(
            Float64MultiArray, names.JOINT_COMMAND,
            lambda m: commands.append(convert.motor_from_msg(m, 3)), qos_profile(qos.COMMAND)),
        probe.node.create_subscription(
            JointState, names.JOINT_STATES,
            lambda m: states.__setitem__(convert.stamp_to_ns(m.header.stamp),
                                         np.array(m.position)),
            # a deep history: the probe, a Python reader, must not drop the capture's state
            # among the 250 Hz states of the idle lock-step simulator
            qos_profile(qos.QosSpec(depth=1000))),
        probe.node.create_subscription(
            DiagnosticStatus, names.SOFM_BABBLE_STEP,
            lambda m: reports.append(convert.babble_step_from_msg(m)), qos_profile(qos.EVENTS)),
    ]
    try:
        deadline = time.monotonic() + 30
        while probe.node.count_publishers(names.SOFM_BABBLE_STEP) == 0 \
                and time.monotonic() < deadline:
            time.sleep(0.1)
        # the probe's subscriptions matched before the first command
        while not states and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(1.0)
        assert probe.call(names.SOFM_SET_BABBLE, SetBool, SetBool.Request(data=True)).success
        deadline = time.monotonic() + 60
        while len(reports) < 10 and time.monotonic() < deadline:
            ros_graph.assert_alive()
            time.sleep(0.1)
        assert probe.call(names.SOFM_SET_BABBLE, SetBool, SetBool.Request(data=False)).success
        time.sleep(0.5)
    finally:
        for sub in subs:
            probe.node.destroy_subscription(sub)
    assert len(reports) >= 10, ros_graph.logs()
    assert [e.step for e in reports] == list(range(1, len(reports) + 1))
    sent = [u for i, u in enumerate(commands) if i == 0 or not np.array_equal(u, commands[i - 1])]
    assert len(sent) >= len(reports)     # (a re-sent command after a trigger timeout: once)
    # where each command brings the arm at rest, in-process
    arm = make_arm('planar')
    rests = []
    for u in sent:
        arm.apply_motor(u)
        arm.settle()
        rests.append(arm.joint_angles())
    rests = np.array(rests)
    learned = [e for e in reports if e.learned]
    assert len(learned) >= 8, reports
    stamps = [e.stamp_ns for e in reports]
    assert stamps == sorted(set(stamps))      # one view per step, in order
    # the capture's state, published with it
    checked = [e for e in learned if e.stamp_ns in states]
    assert len(checked) >= 6, (len(checked), learned)
    for e in checked:
        theta = states[e.stamp_ns]
        nearest = int(np.argmin(np.abs(rests - theta).max(axis=1)))
        assert nearest == e.step - 1, (e, theta, rests[e.step - 2:e.step + 1])
        assert np.abs(rests[e.step - 1] - theta).max() < 0.05
    ros_graph.assert_alive()
