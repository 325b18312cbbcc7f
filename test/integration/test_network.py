"""`--network` across hosts: two network namespaces joined by a veth pair stand for two hosts.

Host A runs `launch/sim.sh planar --only softarm_sim --network`; host B runs a small rclpy
program with the shipped network profile (as `--network` gives every node there): it must
receive A's joint_states over the link and command A's arm back. The namespaces, their link
and addresses (a private /24 that exists only inside them) are made by the fixture and
deleted whatever the test did. Needs root (`ip netns add`); skipped only where that is refused.
"""

import json
import os
import subprocess
import sys

import pytest

from helpers.launch_script import ROOT, Script, script_env
from helpers.ros_graph import next_domain_id

pytestmark = pytest.mark.integration

# Host B: joint_states from A, then a joint command to A, then A's arm where it was sent.
PROBE = r'''
import json, sys, time
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from softarm_control.ros.graph_probe import GraphProbe
from softarm_msgs import qos

with GraphProbe(int(sys.argv[1])) as probe:
    first = probe.wait_for_message('joint_states', JointState, timeout=60)
    n = len(probe.collect('joint_states', JointState, 2.0))
    cmd = probe.publisher('joint_command', Float64MultiArray, qos.COMMAND)
    probe.wait_for_subscribers('joint_command', timeout=30)
    cmd.publish(Float64MultiArray(data=[0.9, 0.5, 0.5]))     # shoulder to 0.9 of its range
    moved = probe.wait_for_message(
        'joint_states', JointState, timeout=30,
        condition=lambda m: abs(m.position[0] - (-1.5708 + 0.9 * 3.1416)) < 0.05)
    print(json.dumps({'names': list(first.name), 'received_in_2s': n,
                      'shoulder_after_command': moved.position[0]}))
'''


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(['ip', *args], capture_output=True, text=True, check=check, timeout=30)


@pytest.fixture
def two_hosts():
    """(netns A, A's link, netns B, B's link): A 10.231.x.1/24 <-veth-> B 10.231.x.2/24."""
    tag = f'sa{os.getpid() % 100000}'
    a, b = f'{tag}-host-a', f'{tag}-host-b'
    va, vb = f'{tag}va', f'{tag}vb'
    for ns in (a, b):             # left by a killed run of the same pid: not ours to keep
        _ip('netns', 'del', ns, check=False)
    refused = _ip('netns', 'add', a, check=False)
    if refused.returncode != 0:
        pytest.skip(f'`ip netns add` refused here ({refused.stderr.strip()}): '
                    'needs root and network namespaces')
    subnet = f'10.231.{os.getpid() % 250}'
    try:
        _ip('netns', 'add', b)
        _ip('link', 'add', va, 'type', 'veth', 'peer', 'name', vb)
        _ip('link', 'set', va, 'netns', a)
        _ip('link', 'set', vb, 'netns', b)
        for ns, dev, host in ((a, va, 1), (b, vb, 2)):
            _ip('-n', ns, 'addr', 'add', f'{subnet}.{host}/24', 'dev', dev)
            _ip('-n', ns, 'link', 'set', dev, 'up')
            _ip('-n', ns, 'link', 'set', 'lo', 'up')
        yield a, va, b, vb
    finally:
        for ns in (a, b):         # deleting a namespace removes its end of the veth pair
            _ip('netns', 'del', ns, check=False)


def _rx_bytes(ns: str, dev: str) -> int:
    out = _ip('-n', ns, '-s', '-j', 'link', 'show', dev).stdout
    return int(json.loads(out)[0]['stats64']['rx']['bytes'])


def test_only_softarm_sim_on_host_a_is_seen_and_commanded_from_host_b(two_hosts, tmp_path):
    a, va, b, vb = two_hosts
    domain = next_domain_id()
    env = script_env(domain)
    env.pop('FASTDDS_DEFAULT_PROFILES_FILE', None)
    sim = Script(['ip', 'netns', 'exec', a, 'launch/sim.sh', 'planar', '--only', 'softarm_sim',
                  '--network', '--run-dir', str(tmp_path / 'host_a')], env)
    try:
        sim.wait_for_line(r'graph up', timeout=90)
        assert 'Fast DDS profile config/fastdds_network.xml' in sim.text
        assert va in sim.text.split('fastdds_network.xml', 1)[1].splitlines()[0]   # its link
        before = _rx_bytes(b, vb)
        # Host B as a node there would be: the network profile, discovery on the subnet.
        env_b = {**env, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                 'FASTDDS_DEFAULT_PROFILES_FILE': str(ROOT / 'config' / 'fastdds_network.xml')}
        probe = subprocess.run(['ip', 'netns', 'exec', b, sys.executable, '-c', PROBE, str(domain)],
                               capture_output=True, text=True, env=env_b, timeout=180, cwd=ROOT)
        assert probe.returncode == 0, f'host B:\n{probe.stdout}\n{probe.stderr}\nhost A:\n{sim.text}'
        got = json.loads(probe.stdout.strip().splitlines()[-1])
        assert got['names'] == ['shoulder', 'elbow', 'wrist']
        assert got['received_in_2s'] > 50
        # It came over the link, not through a shortcut: at least the samples' payload.
        assert _rx_bytes(b, vb) - before > got['received_in_2s'] * 9 * 8
    finally:
        sim.kill()
    assert sim.wait(timeout=30) in (0, 130), sim.text
