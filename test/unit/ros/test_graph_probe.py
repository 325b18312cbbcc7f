"""GraphProbe, in-process over real DDS in a domain of its own: a latched sample published
before the wait arrives, and subscriptions churned from the caller's thread leave the probe
listening."""

import time

import pytest
from std_msgs.msg import String

from helpers.ros_graph import next_domain_id
from softarm_control.ros.graph_probe import GraphProbe
from softarm_control.ros.runtime import qos_profile
from softarm_msgs.qos import LATCHED, STATE


@pytest.fixture
def probe():
    with GraphProbe(domain_id=next_domain_id(), name='probe_under_test') as p:
        yield p


def test_a_latched_sample_published_before_the_wait_arrives(probe):
    pub = probe.publisher('/latched_text', String, LATCHED)
    pub.publish(String(data='urdf'))
    assert probe.wait_for_message('/latched_text', String, qos=LATCHED, timeout=10).data == 'urdf'


def test_subscriptions_made_and_destroyed_from_another_thread_leave_the_probe_listening(probe):
    # rclpy raises InvalidHandle out of spin when a subscription's event handlers are
    # destroyed just as the executor adds them to its wait set; that used to end the probe's
    # thread silently (a probe alive but deaf). A busy topic keeps the executor building
    # wait sets while this thread churns subscriptions.
    pub = probe.publisher('/busy', String, STATE)
    heard: list[String] = []
    probe.node.create_subscription(String, '/busy', heard.append, qos_profile(STATE))
    for k in range(20):     # a longer wait-set build: a wider window for the race
        probe.node.create_subscription(String, f'/idle{k}', lambda m: None, qos_profile(STATE))
    for i in range(1500):       # bounded by its count, not by a clock
        subs = [probe.node.create_subscription(String, f'/churn{k}', lambda m: None,
                                               qos_profile(STATE)) for k in range(4)]
        pub.publish(String(data=str(i)))
        for sub in subs:
            probe.node.destroy_subscription(sub)
    # the first subscription still hears (published until it does: a bound, not a timing)
    deadline = time.monotonic() + 10
    while not any(m.data == 'still there' for m in heard):
        assert time.monotonic() < deadline, f'deaf after the churn; {len(heard)} heard before'
        pub.publish(String(data='still there'))
        time.sleep(0.05)
    assert probe.error is None and probe._thread.is_alive(), probe.error
