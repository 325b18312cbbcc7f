"""Bad messages on every subscription of every node: never a crash, a throttled warning that
names the topic and the fault.

Each node is built in-process (its own rclpy context, the arm's parameter file), its
subscriptions are listed from the node itself, and their callbacks are called directly with
hypothesis-generated messages of each subscription's type (NaN / inf, oversized arrays,
wrong encodings and sizes, zero camera matrices, stamps out of order). Then, for every
subscription that validates its messages, a message that is certainly bad must produce a
warning naming the topic.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager

import pytest
import rclpy
from geometry_msgs.msg import Point, PointStamped, Pose, PoseStamped, Quaternion
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.impl import rcutils_logger
from rclpy.impl.logging_severity import LoggingSeverity
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray, String

from helpers.message_strategies import STRATEGIES, messages
from softarm_core.paths import arm_config

NAN = math.nan

#: A message of each type that no validating callback may take.
CERTAINLY_BAD = {
    JointState: lambda: JointState(name=['a'], position=[NAN], velocity=[NAN]),
    Float64MultiArray: lambda: Float64MultiArray(data=[NAN] * 3),
    PointStamped: lambda: PointStamped(point=Point(x=NAN, y=0.0, z=0.0)),
    PoseStamped: lambda: PoseStamped(pose=Pose(position=Point(x=math.inf),
                                               orientation=Quaternion(w=1.0))),
    Image: lambda: Image(height=4, width=4, encoding='mono16', step=8, data=bytes(32)),
    CameraInfo: lambda: CameraInfo(width=640, height=480),     # k all zero: uncalibrated
    String: lambda: String(data='<robot'),                      # robot_description
}


def _node_classes():
    from softarm_control.nodes.cerebellar_corrector import CerebellarCorrectorNode
    from softarm_control.nodes.experiment import ExperimentNode
    from softarm_control.nodes.servo_bridge import ServoBridgeNode
    from softarm_control.nodes.sim import SimNode
    from softarm_control.nodes.sofm_controller import SofmControllerNode
    from softarm_control.nodes.target_detector import TargetDetectorNode
    from softarm_control.nodes.viewer import ViewerNode
    return {
        'sofm_controller': (SofmControllerNode, 'planar', []),
        'cerebellar_corrector': (CerebellarCorrectorNode, 'planar', []),
        'target_detector': (TargetDetectorNode, 'planar', []),
        'experiment': (ExperimentNode, 'planar', ['run_dir:=/nonexistent-run-dir']),
        'softarm_sim': (SimNode, 'planar', ['publish_cameras:=false']),
        'softarm_sim_softarm': (SimNode, 'softarm', ['publish_cameras:=false']),
        'servo_bridge': (ServoBridgeNode, 'hardware', ['port:=/nonexistent-serial-port']),
        'viewer': (ViewerNode, 'planar', ['port:=0']),
    }


NODES = ['sofm_controller', 'cerebellar_corrector', 'target_detector', 'experiment',
         'softarm_sim', 'softarm_sim_softarm', 'servo_bridge', 'viewer']


@contextmanager
def built(key: str, monkeypatch) -> Iterator[rclpy.node.Node]:
    cls, config, params = _node_classes()[key]
    if key == 'experiment':
        # Its worker thread would drive a graph that is not there; only callbacks are tested.
        monkeypatch.setattr(cls, '_main', lambda self: None)
    args = ['node', '--ros-args', '--params-file', str(arm_config(config))]
    for p in params:
        args += ['-p', p]
    rclpy.init(args=args)
    node = None
    try:
        node = cls()
        if key == 'viewer':
            node._add_camera('overhead')   # what it subscribes once it sees a camera
        yield node
    finally:
        if node is not None:
            getattr(node, 'close', lambda: None)()
            node.destroy_node()
        rclpy.shutdown()


@pytest.fixture
def warnings(monkeypatch) -> list[str]:
    """Every warning any node emits during the test (what passed rclpy's own throttling):
    taken where rclpy hands a message to rcutils, so every call site keeps its identity."""
    logged: list[str] = []
    real = rcutils_logger._rclpy

    class Recorder:
        def __getattr__(self, name):
            return getattr(real, name)

        def rclpy_logging_rcutils_log(self, severity, name, message, *caller):
            if severity == LoggingSeverity.WARN:
                logged.append(str(message))
            return real.rclpy_logging_rcutils_log(severity, name, message, *caller)
    monkeypatch.setattr(rcutils_logger, '_rclpy', Recorder())
    return logged


def subscriptions(node) -> list:
    subs = [s for s in node.subscriptions if s.msg_type in STRATEGIES]
    assert subs, f'{node.get_name()} subscribes nothing this test knows'
    return subs


@pytest.mark.parametrize('key', NODES)
def test_generated_messages_never_crash_a_callback(key, monkeypatch, warnings):
    with built(key, monkeypatch) as node:
        # Taken now: a message may make the node unsubscribe (the corrector while babbling),
        # and a destroyed subscription has no topic name; its callback still takes messages
        # (one in flight as it goes).
        subs = [(s.topic_name, s.msg_type, s.callback) for s in subscriptions(node)]

        @settings(max_examples=6 * len(subs), deadline=None,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
        @given(data=st.data())
        def feed(data):
            topic, msg_type, callback = data.draw(st.sampled_from(subs), label='subscription')
            callback(data.draw(messages(msg_type), label=topic))

        feed()


@pytest.mark.parametrize('key', NODES)
def test_a_bad_message_is_warned_about_naming_the_topic(key, monkeypatch, warnings):
    with built(key, monkeypatch) as node:
        checked = 0
        for sub in subscriptions(node):
            bad = CERTAINLY_BAD.get(sub.msg_type)
            if bad is None:
                continue
            if sub.topic_name.endswith(('motor_command', '/joint_command', '/pressure_command')) \
                    and key == 'experiment':
                continue    # the experiment only counts commands (their content is not used)
            before = len(warnings)
            sub.callback(bad())
            topic = sub.topic_name.lstrip('/')
            said = warnings[before:]
            assert any(topic in w for w in said), \
                f'{node.get_name()}: no warning naming {topic} for a bad message: {said}'
            sub.callback(bad())                  # the same fault again: throttled
            assert not any(topic in w for w in warnings[before + len(said):]), \
                f'{node.get_name()}: {topic} warned twice in a row'
            checked += 1
        assert checked, f'{node.get_name()}: no subscription checked'
