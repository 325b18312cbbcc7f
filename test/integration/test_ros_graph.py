"""The integration-test helper itself: isolation, waiting, and cleanup of what it started."""

import os
import sys
import textwrap

import pytest
from std_msgs.msg import String

from helpers.ros_graph import RosGraph
from softarm_control.ros.graph_probe import GraphTimeout
from softarm_msgs.qos import STATE

TALKER = textwrap.dedent('''
    import rclpy, sys
    from std_msgs.msg import String
    rclpy.init()
    node = rclpy.create_node('talker')
    pub = node.create_publisher(String, 'chatter', 10)
    node.create_timer(0.05, lambda: pub.publish(String(data='hi')))
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
''')

pytestmark = pytest.mark.integration


def test_start_wait_receive_and_cleanup(ros_graph: RosGraph):
    proc = ros_graph.start(sys.executable, '-c', TALKER, name='talker')
    ros_graph.wait_for_topics(['chatter'], timeout=20)
    msg = ros_graph.probe.wait_for_message('chatter', String, timeout=10)
    assert msg.data == 'hi'
    ros_graph.close()
    assert proc.poll() is not None, 'close() must stop every process it started'


def test_domains_are_isolated(tmp_path):
    a, b = RosGraph(tmp_path / 'a'), RosGraph(tmp_path / 'b')
    try:
        assert a.domain_id != b.domain_id
        a.start(sys.executable, '-c', TALKER, name='talker')
        a.wait_for_topics(['chatter'], timeout=20)
        with pytest.raises(GraphTimeout):
            b.probe.wait_for_topics(['chatter'], timeout=2)
    finally:
        a.close()
        b.close()


def test_dead_process_is_reported_with_its_log(ros_graph: RosGraph):
    ros_graph.start(sys.executable, '-c', 'import sys; print("boom"); sys.exit(3)', name='dies')
    with pytest.raises(AssertionError, match='boom'):
        ros_graph.wait_for_topics(['never'], timeout=10)


def test_sigkill_after_grace_for_a_process_ignoring_sigint(ros_graph: RosGraph):
    code = 'import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); print("up", flush=True); time.sleep(60)'
    proc = ros_graph.start(sys.executable, '-c', code, name='stubborn')
    import time
    deadline = time.monotonic() + 10
    while 'up' not in ros_graph.log('stubborn') and time.monotonic() < deadline:
        time.sleep(0.05)
    ros_graph.stop('stubborn', timeout=1.0)
    assert proc.poll() is not None
    with pytest.raises(ProcessLookupError):
        os.killpg(proc.pid, 0)


def test_wait_for_messages_on_several_topics_at_once(ros_graph: RosGraph):
    ros_graph.start(sys.executable, '-c', TALKER, name='talker')
    ros_graph.wait_for_topics(['chatter'], timeout=20)
    got = ros_graph.probe.wait_for_messages({'chatter': (String, STATE)}, timeout=10)
    assert got['chatter'].data == 'hi'
    with pytest.raises(GraphTimeout, match=r"\['silent'\]"):
        ros_graph.probe.wait_for_messages({'chatter': (String, STATE),
                                           'silent': (String, STATE)}, timeout=2)
