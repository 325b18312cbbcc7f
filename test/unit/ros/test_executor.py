"""`make_executor`: which executor a node spins with, and that the EventsExecutor does what the
graph's nodes ask of an executor (sim-time and steady timers, subscriptions made in a
callback, services), in-process over real DDS in a domain of its own."""

from __future__ import annotations

import time

import pytest
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Empty
from std_srvs.srv import Trigger

from helpers.ros_graph import next_domain_id
from softarm_control.ros.runtime import EXECUTOR_ENV, make_executor
from softarm_core.config import ConfigError
from softarm_msgs import convert


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=next_domain_id())
    try:
        yield ctx
    finally:
        rclpy.shutdown(context=ctx)


def _spin_until(executor, done, timeout_s: float = 10.0, each=lambda: None) -> bool:
    """Call `each`, then spin for 5 ms (the EventsExecutor takes one event per spin_once:
    all that `each` caused is handled before the next), until `done()` or the timeout."""
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        each()
        drained = time.monotonic() + 0.005
        while time.monotonic() < drained:
            executor.spin_once(timeout_sec=0.001)
    return done()


def test_a_node_spins_on_the_events_executor_unless_it_has_guards_or_is_told(context, monkeypatch):
    node = Node('plain', context=context)
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    assert type(make_executor(node)).__name__ == 'EventsExecutor'
    assert isinstance(make_executor(node, threads=2), MultiThreadedExecutor)
    monkeypatch.setenv(EXECUTOR_ENV, 'single')
    assert isinstance(make_executor(node), SingleThreadedExecutor)
    monkeypatch.delenv(EXECUTOR_ENV)
    # the EventsExecutor does not take guard conditions: a node with one gets the Python one
    guarded = Node('guarded', context=context)
    guarded.create_guard_condition(lambda: None)
    assert isinstance(make_executor(guarded), SingleThreadedExecutor)
    monkeypatch.setenv(EXECUTOR_ENV, 'fast')
    with pytest.raises(ConfigError, match=f"{EXECUTOR_ENV}='fast'.*events, single"):
        make_executor(node)


def test_the_events_executor_runs_what_the_nodes_use(context, monkeypatch):
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    node = Node('user', context=context,
                parameter_overrides=[Parameter('use_sim_time', value=True)])
    peer = Node('peer', context=context)
    executor = make_executor(node)
    assert type(executor).__name__ == 'EventsExecutor'
    executor.add_node(node)
    clock_pub = peer.create_publisher(ClockMsg, '/clock', 1)
    sim_ns = [0]

    def tick_clock() -> None:          # 10 ms of simulated time per spin
        sim_ns[0] += 10_000_000
        clock_pub.publish(convert.clock_msg(sim_ns[0]))

    # a sim-time timer fires on simulated time: 0.5 s of it, not of wall time
    fired: list[int] = []
    node.create_timer(0.5, lambda: fired.append(node.get_clock().now().nanoseconds))
    assert _spin_until(executor, lambda: len(fired) >= 3, each=tick_clock)
    assert [round(t / 1e8) for t in fired[:3]] == [5, 10, 15]
    # a steady timer (the controller's trigger timeout) fires with no clock at all
    steady: list[float] = []
    node.create_timer(0.05, lambda: steady.append(time.monotonic()),
                      clock=Clock(clock_type=ClockType.STEADY_TIME))
    assert _spin_until(executor, lambda: len(steady) >= 2)
    # a subscription made inside a callback (the experiment's style) is served
    got: list[Empty] = []
    made: list[object] = []

    def subscribe_once() -> None:
        if not made:
            made.append(node.create_subscription(Empty, 'ping', got.append, 10))
    node.create_timer(0.05, subscribe_once, clock=Clock(clock_type=ClockType.STEADY_TIME))
    ping = peer.create_publisher(Empty, 'ping', 10)
    assert _spin_until(executor, lambda: bool(got), each=lambda: ping.publish(Empty()))
    # a service is answered
    node.create_service(Trigger, 'ask', lambda req, res: setattr(res, 'success', True) or res)
    client = peer.create_client(Trigger, 'ask')
    assert client.wait_for_service(timeout_sec=10.0)
    future = client.call_async(Trigger.Request())
    helper = SingleThreadedExecutor(context=context)
    helper.add_node(peer)
    assert _spin_until(executor, future.done, each=lambda: helper.spin_once(timeout_sec=0.0))
    assert future.result().success
    executor.shutdown(timeout_sec=1.0)
    helper.shutdown(timeout_sec=1.0)


def test_a_reset_steady_timer_waits_a_full_period_from_its_last_reset(context, monkeypatch):
    """What the corrector's hold relies on: `timer.reset()` restarts the period on the
    EventsExecutor, so a timer reset by every event fires only once none came for a
    period. Judged on the times seen (a stalled spin on a loaded machine is a real gap,
    and a fire after it is right), not on a count."""
    monkeypatch.delenv(EXECUTOR_ENV, raising=False)
    node = Node('held', context=context)
    executor = make_executor(node)
    assert type(executor).__name__ == 'EventsExecutor'
    executor.add_node(node)
    period = 0.3
    fired: list[float] = []
    timer = node.create_timer(period, lambda: fired.append(time.monotonic()),
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
    resets: list[float] = [time.monotonic()]

    def reset() -> None:                # an event every 50 ms, as commands come
        if time.monotonic() - resets[-1] >= 0.05:
            timer.reset()
            resets.append(time.monotonic())

    end = time.monotonic() + 1.5
    _spin_until(executor, lambda: time.monotonic() >= end, each=reset)
    for t in fired:                     # each fire a full period after the reset before it
        assert t - max(r for r in resets if r < t) >= 0.9 * period, (t, resets)
    assert len(resets) > 1.5 / period   # resets came faster than the period
    # no more resets: it fires again, a period after the last one
    stopped = len(fired)
    assert _spin_until(executor, lambda: len(fired) > stopped, timeout_s=10.0)
    assert fired[-1] - resets[-1] >= 0.9 * period
    executor.shutdown(timeout_sec=1.0)
