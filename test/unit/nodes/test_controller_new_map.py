"""sofm_controller/new_map, in-process (node built here, no graph): a fresh, untrained map and
babbling session, at once when joint_states told the joint count, else at the first
joint_states; refused while babbling, the map kept."""

from __future__ import annotations

import numpy as np
import pytest
from std_srvs.srv import SetBool, Trigger

from helpers.in_process_node import in_process_node
from softarm_msgs import convert

JOINTS = ['j0', 'j1', 'j2']


@pytest.fixture
def node():
    from softarm_control.nodes.sofm_controller import SofmControllerNode
    with in_process_node(SofmControllerNode) as n:
        yield n


def _joint_states(node, stamp_ns: int) -> None:
    node._on_joint_states(convert.joint_state_to_msg(JOINTS, np.full(3, 0.1), np.zeros(3),
                                                     stamp_ns))


def _new_map(node) -> Trigger.Response:
    return node._on_new_map(Trigger.Request(), Trigger.Response())


def test_before_the_joint_count_is_known_the_map_comes_with_the_first_joint_states(node):
    reply = _new_map(node)
    assert reply.success and 'first joint_states' in reply.message, reply.message
    assert node._map is None
    _joint_states(node, 1_000_000)
    assert node._map is not None and node._map.t == 0
    assert node._map.dims.n_joints == len(JOINTS)


def test_a_new_map_replaces_a_learned_one_and_is_refused_while_babbling(node):
    _joint_states(node, 1_000_000)
    first = _new_map(node)
    assert first.success and '0 steps learned' in first.message, first.message
    smap = node._map
    smap.train_step(np.array([0.5, 0.5]), np.full(3, 0.1), np.full(3, 0.5))
    assert smap.t == 1
    node._on_set_babble(SetBool.Request(data=True), SetBool.Response())
    refused = _new_map(node)
    assert not refused.success and 'babbling' in refused.message
    assert node._map is smap                        # kept
    node._on_set_babble(SetBool.Request(data=False), SetBool.Response())
    again = _new_map(node)
    assert again.success and '0 steps learned' in again.message
    assert node._map is not smap and node._map.t == 0
    assert node._session.counts.steps == 0
