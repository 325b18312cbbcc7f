"""The fault matrix: what the graph does when one of its processes dies, stalls or restarts.

- SIGKILL of each node in the middle of a demo.sh run (babbling): the script stops the graph,
  names the node, and results.json holds the results so far, marked incomplete.
- SIGSTOP of the detector for 5 s: the experiment warns, and carries on when it is back.
- SIGSTOP of the simulator for good (simulated time stops): the experiment fails naming it
  within its stall timeout, demo.sh shows that message, and its shutdown continues the
  stopped simulator with its SIGINT instead of waiting out the grace period.
- Twenty subscribers, four at a time, SIGKILLed while the simulator publishes images and
  joint_states to them: the simulator keeps publishing.
Small: 320x240 frames, one target, three practice movements; each in its own ROS domain. The
runs stopped in their babbling go at real time (`--speed 1`), the one that finishes at the
default pace (lock-step: with the detector stopped, each triggered step waits out its
timeouts and is skipped; at `--speed 4` the same test took 49 s in the suite, 29 s now).
"""

from __future__ import annotations

import json
import os
import signal
import sys
import textwrap
import time
from pathlib import Path

import pytest
from sensor_msgs.msg import Image, JointState

from helpers.launch_script import Script, alive
from helpers.ros_graph import RosGraph, next_domain_id
from helpers.small_params import small_params
from softarm_core.paths import arm_config
from softarm_msgs import convert, names, qos

pytestmark = pytest.mark.integration

GRAPH = ['softarm_sim', 'target_detector', 'sofm_controller', 'cerebellar_corrector']
STALL_S = 10.0     # the experiment's stall_timeout_s here: more than the 5 s stop below
# ... except where simulated time is stopped for good: that wait is the test's own length
STOPPED_STALL_S = 4.0


def _small(stall_s: float = STALL_S) -> str:
    return small_params(3, f"""experiment:
  ros__parameters:
    stall_timeout_s: {stall_s}
    silence_warn_s: 2.0
""")


SMALL = _small()


@pytest.fixture
def demo(tmp_path):
    started: list[Script] = []

    def start(steps: int, speed: float, stall_s: float = STALL_S) -> Script:
        small = tmp_path / 'small.yaml'
        small.write_text(_small(stall_s))
        env = {**os.environ, 'ROS_DOMAIN_ID': str(next_domain_id()), 'PYTHONUNBUFFERED': '1'}
        # --grace 20: a stopped experiment writes its results so far (with plots) before it
        # exits, which takes longer than 5 s on a loaded machine; a SIGKILL then loses the note.
        # `speed`: a run stopped in its babbling goes at real time (1), hardware-like: at 4 the
        # simulator rendered 40 frames a wall second for the detector and the map to take, all
        # through start-up, for a fault that only needs the graph babbling (the five kills:
        # 157 -> 84 CPU-s alone); a run that must finish goes at the default, lock-step (0).
        script = Script(['launch/demo.sh', '--steps', str(steps), '--targets', '1',
                         '--seed', '3', '--speed', str(speed), '--grace', '20',
                         '--params', str(small), '--run-dir', str(tmp_path / 'run')], env)
        started.append(script)
        return script

    yield start
    for s in started:
        s.kill()


def _babbling(script: Script) -> dict[str, int]:
    """Once the experiment babbles (the untrained baseline is scored): the pids."""
    script.wait_for_line(r'phase babble', timeout=150)
    return script.pids()


@pytest.mark.heavy(20)
@pytest.mark.parametrize('node', [*GRAPH, 'experiment'])
def test_a_node_killed_mid_run_stops_the_graph_named_with_the_results_so_far(
        node, demo, tmp_path):
    script = demo(steps=3000, speed=1)
    pids = _babbling(script)
    os.kill(pids[node], signal.SIGKILL)
    code = script.wait(timeout=60)
    assert code != 0, script.text
    assert f'FAILED: {node} exited with code 137' in script.text, script.text
    assert not [n for n, p in pids.items() if alive(p)], 'processes left after demo.sh'
    results = json.loads((tmp_path / 'run' / 'results.json').read_text())
    assert results['complete'] is False, results
    assert results['targets'][0]['untrained_m'] is not None      # the baseline, kept
    assert 'INCOMPLETE' in (tmp_path / 'run' / 'results.md').read_text()
    if node != 'experiment':       # it was stopped by the script, and says so
        assert any(n.startswith('run stopped') for n in results['notes']), results['notes']


@pytest.mark.heavy(45)
def test_a_detector_stopped_for_5_s_is_warned_about_and_the_run_goes_on(demo, tmp_path):
    script = demo(steps=30, speed=0)
    pids = _babbling(script)
    os.kill(pids['target_detector'], signal.SIGSTOP)
    try:
        time.sleep(5.0)
    finally:
        os.kill(pids['target_detector'], signal.SIGCONT)
    code = script.wait(timeout=240)
    assert code == 0, script.text
    log = (tmp_path / 'run' / 'experiment.log').read_text()
    assert 'no camera/*/hand_px or target_px for' in log, log[-3000:]
    assert 'target_detector back after' in log, log[-3000:]
    assert json.loads((tmp_path / 'run' / 'results.json').read_text())['complete'] is True


@pytest.mark.heavy(25)
def test_simulated_time_stopping_fails_the_experiment_with_the_reason(demo, tmp_path):
    script = demo(steps=3000, speed=1, stall_s=STOPPED_STALL_S)
    pids = _babbling(script)
    os.kill(pids['softarm_sim'], signal.SIGSTOP)     # alive, but /clock and everything stop
    code = script.wait(timeout=STOPPED_STALL_S + 60)
    assert code == 1, script.text
    assert 'experiment failed: babbling: simulated time stopped' in script.text, script.text
    assert 'has softarm_sim (or the servo bridge) stopped?' in script.text
    assert 'FAILED: experiment exited with code 1' in script.text
    assert not [n for n, p in pids.items() if alive(p)], 'processes left after demo.sh'
    # the stopped simulator is continued with its SIGINT, not sat out for the grace period
    assert 'ignored SIGINT' not in script.text, script.text
    assert json.loads((tmp_path / 'run' / 'results.json').read_text())['complete'] is False


SUBSCRIBER = textwrap.dedent('''
    import sys, rclpy
    from sensor_msgs.msg import Image, JointState
    from softarm_control.ros.runtime import qos_profile
    from softarm_msgs import names, qos
    rclpy.init()
    node = rclpy.create_node('listener')
    got = set()
    def seen(what):
        if what not in got:     # once each: the log stays short enough to read
            got.add(what)
            print(f'got {what}', flush=True)
            if len(got) == 2:
                print('got both', flush=True)
    node.create_subscription(Image, names.image_raw('overhead'), lambda m: seen('image'),
                             qos_profile(qos.IMAGE))
    node.create_subscription(JointState, names.JOINT_STATES, lambda m: seen('joints'),
                             qos_profile(qos.STATE))
    print('subscribed', flush=True)
    rclpy.spin(node)
''')


@pytest.mark.heavy(20)
def test_twenty_killed_subscribers_leave_the_simulator_publishing(ros_graph: RosGraph,
                                                                   tmp_path: Path):
    params = tmp_path / 'small.yaml'
    params.write_text(SMALL)
    sim = ros_graph.start('softarm_sim', '--ros-args', '--params-file', str(arm_config('planar')),
                          '--params-file', str(params), name='softarm_sim')
    ros_graph.wait_for_topics([names.JOINT_STATES, names.image_raw('overhead')], timeout=30)
    # SOFTARM_KILLED_SUBSCRIBERS=200: the same check with more (config/fastdds.xml's segment).
    # A few at a time: each waits about 1-2 s for discovery, which they then sit out together.
    total, at_once = int(os.environ.get('SOFTARM_KILLED_SUBSCRIBERS', '20')), 4
    for first in range(0, total, at_once):
        batch = [f'listener{k}' for k in range(first, min(first + at_once, total))]
        # Fast DDS picks their participant ids (the lowest free: a killed listener's). Ids
        # of their own were tried: a whole batch of four then heard nothing in 2 of 6 suite
        # runs (bench/results/shm-restart-2026-12-21/README.md).
        for name in batch:
            ros_graph.start(sys.executable, '-c', SUBSCRIBER, name=name)
        # 30 s to hear both from when a listener has subscribed; its start-up (Python, rclpy)
        # has a bound of its own, so that a slow start on a loaded machine is not taken for
        # silence (the suite with three busy processes beside it: once, a whole batch had
        # heard nothing 30 s after it was started, whether subscribed by then or not unknown).
        started, subscribed = time.monotonic(), {}
        while True:
            logs = {name: ros_graph.log(name) for name in batch}    # each read once a round
            silent = [name for name in batch if 'got both' not in logs[name]]
            if not silent:
                break
            ros_graph.assert_alive()
            now = time.monotonic()
            for name in batch:
                if name not in subscribed and 'subscribed' in logs[name]:
                    subscribed[name] = now
            assert len(subscribed) == len(batch) or now < started + 120, \
                f'listeners not subscribed within 120 s of their start\n{ros_graph.logs()}'
            assert all(now < subscribed[name] + 30 for name in silent if name in subscribed), \
                f'a listener heard nothing within 30 s of subscribing\n{ros_graph.logs()}'
            time.sleep(0.05)
        for name in batch:      # killed while the simulator publishes to them
            ros_graph.stop(name, sig=signal.SIGKILL)
    assert sim.poll() is None, ros_graph.log('softarm_sim')
    probe = ros_graph.probe
    before = convert.stamp_to_ns(probe.wait_for_message(
        names.JOINT_STATES, JointState, timeout=10).header.stamp)
    probe.wait_for_message(names.image_raw('overhead'), Image, timeout=10, qos=qos.IMAGE,
                           condition=lambda m: convert.stamp_to_ns(m.header.stamp) > before)
    assert 'core stopped' not in ros_graph.log('softarm_sim')
