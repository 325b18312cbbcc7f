"""sofm_controller in-process: every camera's target_px is subscribed only while it reaches.
Babbling answers no target, and the pixels were a message per step for nothing; the target
pixels seen before babbling are dropped with the subscription."""

from __future__ import annotations

import numpy as np
import pytest
from std_srvs.srv import SetBool

from helpers.in_process_node import in_process_node, subscribed_topics
from softarm_msgs import convert, names


@pytest.fixture
def node():
    from softarm_control.nodes.sofm_controller import SofmControllerNode
    with in_process_node(SofmControllerNode) as n:
        yield n


def _babble(node, on: bool) -> None:
    assert node._on_set_babble(SetBool.Request(data=on), SetBool.Response()).success


def test_target_pixels_are_heard_only_while_reaching(node):
    target = {names.pixel_point(cam, 'target') for cam in node.cfg.cameras}
    hand = {names.pixel_point(cam, 'hand') for cam in node.cfg.cameras}
    assert not node._babbling and target | hand <= subscribed_topics(node)
    cam = node.cfg.cameras[0]
    node._on_target(cam, convert.point_to_msg(np.array([10.0, 20.0, 0.0]), 5, 'x'))
    assert cam in node._target

    _babble(node, True)
    assert not target & subscribed_topics(node) and hand <= subscribed_topics(node)
    assert node._target == {}                       # pixels of before babbling: gone
    _babble(node, True)                             # again: nothing to undo twice
    assert not target & subscribed_topics(node)

    _babble(node, False)
    assert target | hand <= subscribed_topics(node)
    assert len([s for s in node.subscriptions
                if s.topic_name.lstrip('/') in target]) == len(target)   # once each
