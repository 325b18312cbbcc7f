"""The hardware path as users run it, with the emulated drive and emulated cameras.

- `launch/hardware.sh --emulate`: the whole graph comes up with no simulator: the cameras
  render the emulator's arm, the detector finds the hand in them, the corrector advertises
  pressure_command, and no `sim/*` topic or /clock exists.
"""

from __future__ import annotations

import pytest
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import Image, JointState

from helpers.launch_script import Script, alive, script_env
from helpers.ros_graph import next_domain_id
from softarm_control.ros.graph_probe import GraphProbe
from softarm_msgs import names, qos

pytestmark = pytest.mark.integration

CAMERAS = ('left', 'right')


def test_hardware_sh_emulate_runs_the_whole_graph_without_a_simulator(tmp_path, script_cleanup):
    domain = next_domain_id()
    hw = Script(['launch/hardware.sh', '--emulate', '--run-dir', str(tmp_path / 'run')],
                script_env(domain))
    script_cleanup.append(hw)
    hw.wait_for_line(r'graph up', timeout=120)
    topics = {names.JOINT_STATES: (JointState, qos.STATE)}
    for cam in CAMERAS:
        topics[names.image_raw(cam)] = (Image, qos.IMAGE)
        topics[names.pixel_point(cam, 'hand')] = (PointStamped, qos.STATE)
    with GraphProbe(domain) as probe:
        probe.wait_for_messages(topics, timeout=60)
        listed = [t for t, _ in probe.node.get_topic_names_and_types()]
    assert '/' + names.PRESSURE_COMMAND in listed, listed   # commands only when asked to move
    assert not [t for t in listed if t.startswith('/sim/') or t == '/clock'], listed
    pids = hw.pids()
    assert {'emulate-drive', 'servo_bridge', 'camera_left', 'camera_right'} <= set(pids)
    hw.kill()
    assert not [n for n, p in pids.items() if alive(p)], f'processes left:\n{hw.text}'
