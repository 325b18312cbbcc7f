"""Ctrl-C ends every executable cleanly: SIGINT in the middle of its work gives its exit
code, its last line (how it ended, or its summary) and no traceback.

The graph's nodes are stopped one by one from a running experiment (babbling), the
experiment first; servo_bridge with the emulated drive, camera with a video file,
bag_record and bag_replay --loop on their own.
"""

from __future__ import annotations

import json
import re
import signal
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray

from helpers.ros_graph import RosGraph
from softarm_core.paths import arm_config
from softarm_msgs import names, qos

pytestmark = pytest.mark.integration


def _sigint(graph: RosGraph, name: str, code: int, last: str) -> str:
    """SIGINT to `name`; its exit code must be `code`, its last line match `last`."""
    proc = graph.procs[name]
    assert proc.poll() is None, f'{name} died before the SIGINT:\n{graph.logs()}'
    got = graph.stop(name, sig=signal.SIGINT, timeout=20)   # SIGKILL (-9) after 20 s
    log = graph.log(name)
    lines = [line for line in log.splitlines() if line.strip()]
    assert got == code, f'{name}: exit code {got}\n{log[-3000:]}'
    assert lines and re.fullmatch(last, lines[-1]), f'{name}: last lines {lines[-5:]}'
    assert 'Traceback' not in log, log[-3000:]
    return log


def _wait_log(graph: RosGraph, name: str, text: str, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while text not in graph.log(name):
        graph.assert_alive()
        assert time.monotonic() < deadline, f'no {text!r} in {name}:\n{graph.logs()}'
        time.sleep(0.2)


def test_every_node_of_the_graph_ends_cleanly_on_sigint(ros_graph: RosGraph, tmp_path: Path):
    run_dir = tmp_path / 'run'
    node_params = {
        'softarm_sim': {'model': {'camera_width': 320, 'camera_height': 240},
                        'speed_factor': 2.0},
        'experiment': {'run_dir': str(run_dir), 'steps': 100000, 'targets': 1},
        'sofm_controller': {}, 'target_detector': {}, 'cerebellar_corrector': {}}
    for node, params in node_params.items():
        params['use_sim_time'] = node != 'softarm_sim'
    overrides = tmp_path / 'overrides.yaml'
    overrides.write_text(yaml.safe_dump({n: {'ros__parameters': p}
                                         for n, p in node_params.items()}))
    for node in node_params:
        ros_graph.start(node, '--ros-args', '--params-file', str(arm_config('planar')),
                        '--params-file', str(overrides), name=node)
    _wait_log(ros_graph, 'experiment', 'phase babble', timeout=150)
    ros_graph.probe.wait_for_message(names.MOTOR_COMMAND, Float64MultiArray, timeout=30,
                                     qos=qos.COMMAND)
    # The experiment stopped in the middle: 130 (interrupted), the results so far kept.
    _sigint(ros_graph, 'experiment', 130, r'\[experiment\] stopped by SIGINT')
    results = json.loads((run_dir / 'results.json').read_text())
    assert results['complete'] is False
    assert results['targets'][0]['untrained_m'] is not None
    for node in ('cerebellar_corrector', 'sofm_controller', 'target_detector', 'softarm_sim'):
        _sigint(ros_graph, node, 0, rf'\[{node}\] stopped by SIGINT')


def test_servo_bridge_with_the_emulated_drive_ends_cleanly_on_sigint(ros_graph: RosGraph,
                                                                      tmp_path: Path):
    link = tmp_path / 'drive'
    ros_graph.start('softarm', 'emulate-drive', '--link', str(link), name='emulator')
    deadline = time.monotonic() + 30
    while not link.exists():
        ros_graph.assert_alive()
        assert time.monotonic() < deadline, ros_graph.logs()
        time.sleep(0.05)
    params = tmp_path / 'bridge.yaml'
    params.write_text(yaml.safe_dump({'servo_bridge': {'ros__parameters': {'port': str(link)}}}))
    ros_graph.start('servo_bridge', '--ros-args', '--params-file', str(arm_config('hardware')),
                    '--params-file', str(params), name='servo_bridge')
    ros_graph.wait_for_topics([names.JOINT_STATES], timeout=30)
    ros_graph.probe.wait_for_message(names.JOINT_STATES, JointState, timeout=15)
    _sigint(ros_graph, 'servo_bridge', 0, r'\[servo_bridge\] stopped by SIGINT')


def test_camera_with_a_video_file_ends_cleanly_on_sigint(ros_graph: RosGraph, tmp_path: Path):
    clip = tmp_path / 'clip.avi'
    out = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*'MJPG'), 20.0, (160, 120))
    for i in range(20):
        out.write(np.full((120, 160, 3), 10 * i, np.uint8))
    out.release()
    params = tmp_path / 'camera.yaml'
    params.write_text(yaml.safe_dump({'camera': {'ros__parameters': {
        'camera': 'left', 'source': str(clip), 'loop': True}}}))
    ros_graph.start('camera', '--ros-args', '--params-file', str(params), name='camera')
    ros_graph.wait_for_topics([names.image_raw('left')], timeout=30)
    ros_graph.probe.wait_for_message(names.image_raw('left'), Image, timeout=15, qos=qos.IMAGE)
    _sigint(ros_graph, 'camera', 0, r'\[camera\] stopped by SIGINT')


def test_bag_record_and_bag_replay_loop_end_cleanly_on_sigint(ros_graph: RosGraph,
                                                              tmp_path: Path):
    bag = tmp_path / 'bag'
    ros_graph.start('softarm_sim', '--ros-args', '--params-file', str(arm_config('planar')),
                    '-p', 'softarm_sim:publish_cameras:=false', name='softarm_sim')
    ros_graph.start('bag_record', '-o', str(bag), names.JOINT_STATES, name='bag_record')
    ros_graph.wait_for_topics([names.JOINT_STATES], timeout=30)
    _wait_log(ros_graph, 'bag_record', 'recording joint_states', timeout=30)
    time.sleep(1.0)                 # a second of joint_states in the bag
    ros_graph.stop('softarm_sim')
    _sigint(ros_graph, 'bag_record', 0,
            r'\[bag_record\] [1-9]\d* messages on 1 topic\(s\) in \d+ \w+\(s\) -> .*')
    ros_graph.start('bag_replay', str(bag), '--loop', '--rate', '4', name='bag_replay')
    ros_graph.probe.wait_for_message(names.JOINT_STATES, JointState, timeout=30)
    _sigint(ros_graph, 'bag_replay', 0,
            r'\[bag_replay\] [1-9]\d* messages in .* s .*pass\(es\), max lateness .* ms')
