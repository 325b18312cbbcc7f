"""GraphProbe.wait_for_message on latched topics, in-process over real DDS in a domain of
its own: a wait makes a new subscription now and then (a new late-joiner match), and a
latched sample published before the wait still arrives."""

import pytest
from std_msgs.msg import String

from helpers.ros_graph import next_domain_id
from softarm_control.ros import graph_probe
from softarm_control.ros.graph_probe import GraphProbe, GraphTimeout
from softarm_msgs.qos import LATCHED, STATE


@pytest.fixture
def probe():
    with GraphProbe(domain_id=next_domain_id(), name='probe_under_test') as p:
        yield p


def _count_subscriptions(probe, monkeypatch) -> list[str]:
    made: list[str] = []
    create = probe.node.create_subscription

    def counting(msg_type, topic, *args, **kwargs):
        made.append(topic)
        return create(msg_type, topic, *args, **kwargs)

    monkeypatch.setattr(probe.node, 'create_subscription', counting)
    return made


def test_a_latched_sample_published_before_the_wait_arrives(probe):
    pub = probe.publisher('/latched_text', String, LATCHED)
    pub.publish(String(data='urdf'))
    assert probe.wait_for_message('/latched_text', String, qos=LATCHED, timeout=10).data == 'urdf'


def test_a_wait_on_a_latched_topic_subscribes_anew_until_its_bound(probe, monkeypatch):
    monkeypatch.setattr(graph_probe, 'LATCHED_RESUBSCRIBE_S', 0.2)
    made = _count_subscriptions(probe, monkeypatch)
    with pytest.raises(GraphTimeout, match='no message on /never_latched within 1 s'):
        probe.wait_for_message('/never_latched', String, qos=LATCHED, timeout=1.0)
    assert len(made) >= 3 and set(made) == {'/never_latched'}
    assert probe.node.subscriptions == [] or all(
        s.topic_name != '/never_latched' for s in probe.node.subscriptions)   # none left over


def test_a_wait_on_a_volatile_topic_keeps_one_subscription(probe, monkeypatch):
    monkeypatch.setattr(graph_probe, 'LATCHED_RESUBSCRIBE_S', 0.2)
    made = _count_subscriptions(probe, monkeypatch)
    with pytest.raises(GraphTimeout):
        probe.wait_for_message('/never_sent', String, qos=STATE, timeout=1.0)
    assert made == ['/never_sent']
