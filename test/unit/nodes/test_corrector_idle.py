"""What the corrector does while it has nothing to do (node built in-process, no graph).

- The control tick runs on the node's clock only while a task is practised: a sim-time timer
  fires every control period of simulated time (1000 times a wall second at 10x real time),
  and otherwise (no task, a task done, babbling, disabled) a tick does nothing.
- The hold (the last command repeated for a drive's watchdog) runs on the wall clock, and
  every command sent restarts it: it repeats nothing while commands come faster than it.
- While the map babbles, it subscribes only what it passes through: joint_states, every
  camera's pixels and camera_info come back when babbling ends.
"""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from rclpy.clock import ClockType
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from helpers.in_process_node import in_process_node, subscribed_topics


@pytest.fixture
def node():
    from softarm_control.nodes.cerebellar_corrector import CerebellarCorrectorNode
    # config/planar.yaml: enabled: true
    with in_process_node(CerebellarCorrectorNode) as n:
        yield n


def _enable(node, on: bool) -> None:
    node._on_enable(SetBool.Request(data=on), SetBool.Response())


def test_the_tick_runs_only_while_a_task_is_practised(node):
    tick = node._tick_timer
    assert tick.clock.clock_type == ClockType.ROS_TIME      # the node's (sim) time
    assert tick.is_canceled()                               # no task yet
    # a task in practice (what PracticeLoop holds while one runs)
    node._loop = SimpleNamespace(session=object(), phase='moving', reset=lambda: None,
                                 outcomes=[], tick=lambda now: None,
                                 take_rest_request=lambda: False)
    node._update_tick_timer()
    assert not tick.is_canceled()
    node._loop.phase = 'done'                               # finished: holds its command
    node._on_tick()
    assert tick.is_canceled()
    node._loop.phase = 'settle_map'                         # the next task begun
    node._update_tick_timer()
    assert not tick.is_canceled()
    node._on_babbling(Bool(data=True))
    assert tick.is_canceled()
    node._on_babbling(Bool(data=False))
    assert not tick.is_canceled()
    _enable(node, False)
    assert tick.is_canceled()
    _enable(node, True)
    assert not tick.is_canceled()
    node._loop.session = None                               # dropped
    node._on_tick()
    assert tick.is_canceled()


def test_the_hold_runs_on_the_wall_clock(node):
    holds = [t for t in node.timers if t is not node._tick_timer]
    assert [t.clock.clock_type for t in holds] == [ClockType.STEADY_TIME]


def test_babbling_it_subscribes_only_what_it_passes_through(node):
    from softarm_msgs import names

    def topics() -> set[str]:
        return subscribed_topics(node)

    cams = node.cfg.cameras
    sensing = {names.JOINT_STATES} | {names.camera_info(c) for c in cams} | {
        names.pixel_point(c, o) for c in cams for o in names.OBJECTS}
    sensing = {t.lstrip('/') for t in sensing}
    before = topics()
    assert sensing <= before
    node._on_babbling(Bool(data=True))
    assert topics() == before - sensing
    assert names.MOTOR_COMMAND.lstrip('/') in topics()           # V_s still passes through
    node._on_babbling(Bool(data=True))                         # latched again: no change
    assert topics() == before - sensing
    node._on_babbling(Bool(data=False))
    assert topics() == before
    assert len(list(node.subscriptions)) == len(before)        # none made twice


def test_every_command_sent_restarts_the_hold_which_repeats_the_last(node, monkeypatch):
    """The hold fires only once no command went out for a period: every command sent
    restarts its timer (that a reset restarts the period on the EventsExecutor is
    test/unit/ros/test_executor.py's), and what it repeats is the last command."""
    import numpy as np
    sent, resets = [], []
    monkeypatch.setattr(node._pub, 'publish', sent.append)
    monkeypatch.setattr(node._hold_timer, 'reset', lambda: resets.append(len(sent)))
    node._on_hold()
    assert sent == [] and resets == []                         # nothing to hold yet
    node._send(np.full(3, 0.5))
    assert len(sent) == 1 and resets == [1]                    # restarted after sending
    node._send(np.full(3, 0.25))
    assert len(sent) == 2 and resets == [1, 2]
    node._on_hold()                                            # a period without one
    assert len(sent) == 3 and sent[2] is sent[1]               # the last command again
    assert resets == [1, 2]            # a repeat is periodic: the timer runs on by itself
