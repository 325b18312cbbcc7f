"""A failed publish, injected into the real simulator process (helpers/faults): once, it is
counted (diagnostics), warned about, and the simulator keeps publishing; for good, the node
exits with EXIT_CORE_STOPPED and the reason, and launch/sim.sh stops and names it."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState

from helpers.ros_graph import next_domain_id
from softarm_control.ros.runtime import EXIT_CORE_STOPPED
from softarm_core.paths import arm_config
from softarm_msgs import convert, names, qos

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
FAULTS = str(ROOT / 'test' / 'helpers' / 'faults')


def _fault_env(spec: str) -> dict[str, str]:
    path = os.environ.get('PYTHONPATH', '')
    return {'PYTHONPATH': FAULTS + (os.pathsep + path if path else ''),
            'SOFTARM_FAULT_PUBLISH': spec}


def _start_sim(ros_graph, spec: str):
    return ros_graph.start('softarm_sim', '--ros-args', '--params-file', str(arm_config('planar')),
                           '-p', 'softarm_sim:publish_cameras:=false', name='softarm_sim',
                           env=_fault_env(spec))


def _values(msg: DiagnosticArray) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.status[0].values}


def test_a_publish_failing_once_is_counted_and_the_simulator_goes_on(ros_graph):
    proc = _start_sim(ros_graph, 'softarm_sim /joint_states once@50')
    ros_graph.wait_for_topics([names.JOINT_STATES, names.DIAGNOSTICS], timeout=30)
    probe = ros_graph.probe
    diag = probe.wait_for_message(names.DIAGNOSTICS, DiagnosticArray, timeout=30,
                                  qos=qos.DIAGNOSTICS,
                                  condition=lambda m: _values(m)['publish_failures'] == '1')
    # joint_states keep coming after the failure, newer than the diagnostics that counted it
    counted_ns = convert.stamp_to_ns(diag.header.stamp)
    while True:
        js = probe.wait_for_message(names.JOINT_STATES, JointState, timeout=10)
        if convert.stamp_to_ns(js.header.stamp) > counted_ns:
            break
    assert proc.poll() is None, ros_graph.logs()
    assert 'publishing /joint_states failed (1 so far; going on)' in ros_graph.log('softarm_sim')


def test_a_publisher_failing_for_good_ends_the_node_with_the_reason(ros_graph):
    proc = _start_sim(ros_graph, 'softarm_sim /joint_states always@50')
    try:
        code = proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        raise AssertionError(f'the node lingers alive:\n{ros_graph.logs()}') from None
    log = ros_graph.log('softarm_sim').strip().splitlines()
    assert code == EXIT_CORE_STOPPED, log
    assert log[-1].startswith('[softarm_sim] error: core stopped for good: publishing '
                              '/joint_states failed for'), log[-5:]
    assert 'Traceback' not in '\n'.join(log)


def test_sim_sh_stops_and_names_a_node_whose_core_stopped(tmp_path):
    params = tmp_path / 'nocam.yaml'
    params.write_text('softarm_sim:\n  ros__parameters:\n    publish_cameras: false\n')
    env = {**os.environ, 'ROS_DOMAIN_ID': str(next_domain_id()), 'PYTHONUNBUFFERED': '1',
           **_fault_env('softarm_sim /joint_states always@50')}
    proc = subprocess.Popen(['launch/sim.sh', 'planar', '--only', 'softarm_sim', '--grace', '5',
                             '--params', str(params), '--run-dir', str(tmp_path / 'run')],
                            cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)
        out, _ = proc.communicate()
        raise AssertionError(f'sim.sh still running:\n{out}') from None
    assert proc.returncode != 0, out
    assert 'FAILED: softarm_sim exited' in out and f'code {EXIT_CORE_STOPPED}' in out, out
    assert 'core stopped for good: publishing /joint_states failed' in out, out
