"""A node whose starter dies uncleanly (SIGKILL) stops by itself: no unsupervised leftovers."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

from helpers.launch_script import alive
from helpers.ros_graph import RosGraph
from softarm_core.paths import arm_config
from softarm_msgs import names

pytestmark = pytest.mark.integration


def test_a_node_whose_starter_is_sigkilled_stops(ros_graph: RosGraph, tmp_path):
    log = tmp_path / 'corrector.log'
    starter = subprocess.Popen(
        ['bash', '-c', f'cerebellar_corrector --ros-args --params-file {arm_config("planar")} '
                       f'> {log} 2>&1 & echo $!; wait'],
        stdout=subprocess.PIPE, text=True, env=ros_graph.env, start_new_session=True)
    node_pid = int(starter.stdout.readline())
    try:
        ros_graph.probe.wait_for_subscribers(names.MOTOR_COMMAND, timeout=30)
        os.kill(starter.pid, signal.SIGKILL)
        starter.wait(timeout=10)
        deadline = time.monotonic() + 20
        while alive(node_pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not alive(node_pid), f'the orphaned node still runs\n{log.read_text()}'
        assert log.read_text().rstrip().splitlines()[-1].endswith('is gone'), log.read_text()
    finally:
        if alive(node_pid):
            os.kill(node_pid, signal.SIGKILL)
