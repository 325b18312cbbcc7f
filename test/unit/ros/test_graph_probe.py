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


def test_collect_until_ends_when_the_condition_holds_on_what_came(probe):
    """`until` is asked with the messages so far; the collection ends once it is true (the
    bound, 60 s here, is not sat out: the messages keep coming)."""
    import threading
    pub = probe.publisher('/counted', String, STATE)
    stop = threading.Event()

    def talk() -> None:
        i = 0
        while not stop.is_set():
            pub.publish(String(data=str(i)))
            i += 1
            time.sleep(0.02)
    talker = threading.Thread(target=talk, daemon=True)
    talker.start()
    seen: list[int] = []

    def until(got) -> bool:
        seen.append(len(got))
        return len(got) >= 3
    try:
        got = probe.collect('/counted', String, 60.0, STATE, until=until)
    finally:
        stop.set()
        talker.join(timeout=5)
    assert len(got) >= 3 and seen[-1] >= 3 and all(n < 3 for n in seen[:-1]), seen
    values = [int(m.data) for _, m in got]
    assert values == sorted(values)
