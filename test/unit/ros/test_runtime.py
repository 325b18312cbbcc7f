"""NodeHealth and GuardedPublisher: a failed publish is counted and the caller goes on; a
publisher failing for good, a watched thread that died, or `stop_for_good` stops the node."""

from __future__ import annotations

import pytest
from rclpy._rclpy_pybind11 import RCLError

from softarm_control.ros.runtime import GuardedPublisher, NodeHealth
from softarm_control.ros.throttled import Throttle


class Logger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def warning(self, text: str) -> None:
        self.lines.append(('warning', text))

    def error(self, text: str) -> None:
        self.lines.append(('error', text))


class Context:
    def __init__(self) -> None:
        self.up = True

    def ok(self) -> bool:
        return self.up


class FakePublisher:
    """Raises RCLError for the publishes whose index is in `fail` (all from `fail_from` on)."""

    def __init__(self, fail: set[int] = frozenset(), fail_from: int | None = None) -> None:
        self.topic_name = '/joint_states'
        self.context = Context()
        self.fail, self.fail_from = fail, fail_from
        self.sent: list[object] = []
        self.calls = 0

    def publish(self, msg: object) -> None:
        i, self.calls = self.calls, self.calls + 1
        if i in self.fail or (self.fail_from is not None and i >= self.fail_from):
            raise RCLError('Failed to publish: cannot publish data')
        self.sent.append(msg)

    def get_subscription_count(self) -> int:
        return 7


class FakeNode:
    def __init__(self) -> None:
        self.logger = Logger()

    def get_logger(self) -> Logger:
        return self.logger


def _guarded(pub: FakePublisher, give_up_s: float = 60.0) -> tuple[GuardedPublisher, NodeHealth,
                                                                    FakeNode]:
    node = FakeNode()
    h = NodeHealth(node, warn_period_s=60.0, publish_give_up_s=give_up_s)
    return GuardedPublisher(pub, h, pub.context), h, node


def test_a_publish_that_fails_once_is_counted_warned_and_the_next_goes_out():
    pub = FakePublisher(fail={1})
    guarded, h, node = _guarded(pub)
    results = [guarded.publish(k) for k in range(5)]
    assert results == [True, False, True, True, True]
    assert pub.sent == [0, 2, 3, 4]
    assert h.publish_failures == {'/joint_states': 1}
    assert h.diagnostic_values() == {'publish_failures': '1', 'publish_failing': '-'}
    assert h.stopped is None
    [(level, text)] = node.logger.lines
    assert level == 'warning' and '/joint_states' in text and 'cannot publish data' in text
    assert guarded.get_subscription_count() == 7        # the rest is the rclpy publisher's


def test_failure_warnings_are_throttled_per_topic_and_counted():
    pub = FakePublisher(fail_from=0)
    guarded, h, node = _guarded(pub)
    for k in range(50):
        guarded.publish(k)
    assert h.publish_failures == {'/joint_states': 50}
    assert len(node.logger.lines) == 1
    assert h.diagnostic_values()['publish_failing'] == '/joint_states'
    assert h.stopped is None                              # not yet give_up_s without success


def test_a_publisher_failing_for_good_stops_the_node():
    pub = FakePublisher(fail_from=2)
    guarded, h, node = _guarded(pub, give_up_s=0.0)
    guarded.publish(0)
    guarded.publish(1)
    assert h.stopped is None
    assert guarded.publish(2) is False                   # does not raise: run() ends the node
    assert h.stopped is not None and 'publishing /joint_states failed' in h.stopped
    assert node.logger.lines[-1][0] == 'error'


def test_no_failure_is_counted_while_the_context_shuts_down():
    pub = FakePublisher(fail_from=0)
    pub.context.up = False
    guarded, h, _node = _guarded(pub, give_up_s=0.0)
    assert guarded.publish('x') is False
    assert h.publish_failures == {} and h.stopped is None


def test_other_errors_are_not_swallowed():
    class Broken(FakePublisher):
        def publish(self, msg: object) -> None:
            raise TypeError('wrong message type')

    guarded, _h, _node = _guarded(Broken())
    with pytest.raises(TypeError):
        guarded.publish('x')


def test_a_watch_that_reports_a_reason_stops_the_node_and_the_first_reason_stays():
    h = NodeHealth(FakeNode())
    dead: list[str] = []
    h.watch(lambda: dead[0] if dead else None)
    assert h.stopped is None
    dead.append('physics thread died: RuntimeError()')
    assert h.stopped == 'physics thread died: RuntimeError()'
    h.stop_for_good('later')
    assert h.stopped == 'physics thread died: RuntimeError()'


def test_throttle_is_per_key():
    t = Throttle(60.0)
    assert [t.due('a'), t.due('a'), t.due('b'), t.due('a')] == [True, False, True, False]


def test_run_ends_and_cleans_up_when_the_node_says_it_finished(monkeypatch, capsys):
    """A node whose own work ends (the experiment's worker thread) sets `finished`; `run`
    ends its loop and cleans up in its own thread (a context shut down from the worker's
    thread raced the executor: InvalidHandle in spin_once, a failed demo)."""
    import os
    import signal
    import threading

    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import Bool

    from helpers.ros_graph import next_domain_id
    from softarm_control.ros.runtime import run

    monkeypatch.setenv('ROS_DOMAIN_ID', str(next_domain_id()))
    closed: list[bool] = []

    class Finisher(Node):
        def __init__(self) -> None:
            super().__init__('finisher')
            self.finished = threading.Event()
            for i in range(10):     # handles an executor waits on while the work ends
                self.create_subscription(Bool, f'x{i}', lambda _m: None, 10)
            self._worker = threading.Thread(target=self._work)
            self._worker.start()

        def _work(self) -> None:
            self.finished.wait(0.3)
            self.finished.set()
            # bound: a run() that ignored `finished` would spin for ever; SIGINT ends it
            if not stopped.wait(20.0):
                fallback.append(True)
                os.kill(os.getpid(), signal.SIGINT)

        def close(self) -> None:
            stopped.set()
            self._worker.join(timeout=5.0)
            closed.append(rclpy.ok())     # still up: the clean-up runs in order

    stopped = threading.Event()
    fallback: list[bool] = []
    assert run(Finisher, ['finisher']) == 0
    assert not fallback, 'run() ended only on the SIGINT fallback'
    assert closed == [True]
    assert not rclpy.ok()
    assert 'Traceback' not in capsys.readouterr().err


def test_a_signal_while_the_node_is_built_names_the_node_not_its_class(monkeypatch, capsys):
    """A node whose constructor waits (the servo bridge waits for encoders, and already
    publishes from its thread) can get a SIGINT before it is built: the last line names the
    node by its default name, as it would once built, not by the Python class."""
    import os
    import signal

    import rclpy
    from rclpy.node import Node

    from helpers.ros_graph import next_domain_id
    from softarm_control.ros.runtime import run

    monkeypatch.setenv('ROS_DOMAIN_ID', str(next_domain_id()))

    class SlowToBuild(Node):
        def __init__(self) -> None:
            super().__init__('slow_to_build')
            os.kill(os.getpid(), signal.SIGINT)     # arrives during the build
            raise AssertionError('the signal did not interrupt the build')

    assert run(SlowToBuild, ['slow_to_build'], name='slow_to_build') == 0
    assert not rclpy.ok()
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == '[slow_to_build] stopped by SIGINT', err
