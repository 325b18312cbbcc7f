"""The experiment node in-process (no graph: its worker thread is off).

- A job of the worker runs in the executor's thread, woken by the task it hands over.
- It follows the corrector's practice reports of the task it started. The reports arrive through
its subscription callback, as DDS hands them over. The case: a report of a task the corrector
began before the stage was switched off for this target arrives late, after the node began
listening. That task ends without an outcome (switching off drops it); the node must follow
the task begun for this target, not wait for the dropped one's outcome until it times out.
"""

from __future__ import annotations

import numpy as np
import pytest
import rclpy

from helpers.in_process_node import spun, subscribed_topics
from helpers.ros_graph import next_domain_id
from softarm_control.experiment.procedure import ReachOutcome
from softarm_core.paths import arm_config
from softarm_msgs import convert
from softarm_msgs.practice import PracticeEvent


@pytest.fixture
def node(monkeypatch):
    from softarm_control.nodes.experiment import ExperimentNode
    monkeypatch.setattr(ExperimentNode, '_main', lambda self: None)
    rclpy.init(args=['node', '--ros-args', '--params-file', str(arm_config('planar')),
                     '-p', 'run_dir:=/nonexistent-run-dir', '-p', 'min_wait_s:=0.01',
                     '-p', 'practice_timeout_s:=0.01'],
               domain_id=next_domain_id())     # no other process's reports reach it
    try:
        n = ExperimentNode()
        yield n
        n.destroy_node()
    finally:
        rclpy.shutdown()


@pytest.mark.parametrize('kind', ['events', 'single'])
def test_a_job_runs_in_the_executor_thread_woken_by_its_task(node, kind, monkeypatch):
    """The worker's job wakes the executor at once (no 100 Hz poll): with the slow net timer
    off, the task it hands over (Executor.create_task) alone runs it, in the executor's
    thread, on the executor `run` spins the node with (the EventsExecutor by default, which
    takes no guard condition) and on rclpy's Python one. Spun as `run` spins it (short
    spin_once), so no shutdown from another thread is needed."""
    import threading

    from softarm_control.ros.runtime import EXECUTOR_ENV
    monkeypatch.setenv(EXECUTOR_ENV, kind)
    node._jobs_net.cancel()
    node.cfg.stall_timeout_s = 10.0          # a job that never runs fails the test, bounded
    with spun(node) as (executor, spinner):
        assert (type(executor).__name__ == 'EventsExecutor') == (kind == 'events')
        assert node._in_executor(threading.get_ident) == spinner.ident
        assert node._in_executor(lambda: 7) == 7      # and again
        # the worker's subscriptions are made and destroyed there, and the executor takes them
        sub = node._subscribe(type(convert.practice_to_msg(_event('started', 1))), 'probe',
                              lambda _m: None)
        node._unsubscribe(sub)


def _event(kind: str, task: int, iteration: int = 0, reached: bool = False) -> PracticeEvent:
    return PracticeEvent(kind, task, iteration, 0.05, 0.01, reached, False, 1_000_000_000)


def _deliver(node, events: list[PracticeEvent]) -> None:
    for e in events:
        node._on_practice(convert.practice_to_msg(e))


def _practise(node, monkeypatch, on_enable: list[PracticeEvent]) -> object:
    target = np.array([0.1, 0.2, 0.0])
    node._hand = (np.array([0.1, 0.2, 0.01]), 0)     # the true hand each report comes with
    monkeypatch.setattr(node, '_await_answer', lambda t: 0)
    monkeypatch.setattr(node, '_settled_outcome',
                        lambda: ReachOutcome(np.array([0.1, 0.2, 0.001]), target))
    monkeypatch.setattr(node, 'set_cerebellar',
                        lambda on: _deliver(node, on_enable) if on else None)
    # Simulated time runs on (1 s per poll of a wait) with no report: a wait for an outcome
    # that never comes ends at its bound, which the fixture makes short.

    def clock_runs(*args) -> None:
        node._now_ns += 1_000_000_000
    monkeypatch.setattr(node, '_watch', clock_runs)
    return node.practice(target)


def test_a_late_report_of_a_dropped_task_is_not_followed(node, monkeypatch):
    report = _practise(node, monkeypatch, [
        _event('started', 1),                       # begun before the stage went off
        _event('started', 2),                       # this target's task
        _event('iteration', 2, 1),
        _event('outcome', 2, 1, reached=True)])
    assert report.success and report.iterations == 1
    assert not [n for n in node._notes if 'fell silent' in n]


def test_a_task_without_outcome_is_noted_not_waited_for(node, monkeypatch):
    report = _practise(node, monkeypatch, [_event('started', 1), _event('iteration', 1, 1)])
    assert not report.success and report.iterations == 1
    assert [n for n in node._notes if 'fell silent' in n]


def test_a_dependency_not_heard_yet_is_not_called_stopped(node, monkeypatch):
    warned: list[str] = []
    monkeypatch.setattr(node, 'get_logger', lambda: type('L', (), {
        'warning': lambda self, m: warned.append(m)})())
    begun = node._started
    wall = begun + node.cfg.silence_warn_s + 0.5
    node._watch('waiting for sim/hand', ('clock',), (), begun, wall)
    assert warned and 'no joint_states, sim/hand heard yet' in warned[0], warned
    node._heard['clock'] = wall          # heard, then silent: that is a stop
    node._silent.clear()
    node._watch('waiting for sim/hand', ('clock',), (), begun, wall + node.cfg.silence_warn_s + 1)
    assert 'simulated time stopped' in warned[-1], warned


def test_a_target_the_arm_hides_is_looked_for_again_with_the_arm_out_of_the_way(
        node, monkeypatch):
    """Unseen is known from the frames, not sat out: the detector found the hand in
    UNSEEN_AFTER_FRAMES frames since the target was placed and the target in none. Then the
    arm moves to mid-range, and only frames after that count."""
    from softarm_control.learning.pairing import remember_view
    from softarm_control.nodes.experiment import UNSEEN_AFTER_FRAMES
    cam = "overhead"
    node._cameras = [cam]              # known once its camera_info came
    sent: list = []
    waited: list[str] = []

    def hand_frames(*stamps: int) -> None:
        for stamp in stamps:
            remember_view(node._hand_px_at, stamp, cam, np.zeros(2))

    def wait(ready, what, **_kw):
        waited.append(what)
        if len(waited) == 1:           # placed at 100: frames with the hand, not the target
            hand_frames(50)                                # before the target was placed
            hand_frames(*range(110, 100 + 10 * UNSEEN_AFTER_FRAMES, 10))
            assert not ready(), 'unseen after fewer frames than UNSEEN_AFTER_FRAMES'
            hand_frames(100 + 10 * UNSEEN_AFTER_FRAMES)
        elif len(waited) == 2:         # moved at 500: the frames before do not count
            assert not ready()
            node._target_px_ns[cam] = 510
        return ready()

    def settled(_what):
        node._now_ns = 500
        return True, 500

    monkeypatch.setattr(node, '_place_target', lambda t: 100)
    monkeypatch.setattr(node, '_wait', wait)
    monkeypatch.setattr(node, '_await_settled', settled)
    monkeypatch.setattr(node._motor_pub, 'publish', sent.append)
    node._answered_ns = 600
    node._await_answer(np.array([0.1, 0.2, 0.0]))
    assert [list(m.data) for m in sent] == [[0.5, 0.5, 0.5]]     # planar: mid-range
    assert any('moved to mid-range: seen then' in n for n in node._notes), node._notes
    assert len(waited) == 3, waited       # seeing, seeing once moved, the map answering


def test_babbling_reports_past_the_steps_asked_for_are_not_recorded(node):
    """The controller babbles on until set_babble(False) reaches it, so a report or two may
    come after the last step asked for (a fresh-clone run had 301 rows for 300 steps): the
    workspace records exactly the steps of the run."""
    from softarm_control.experiment.procedure import WorkspaceTracker
    from softarm_msgs.babble import BabbleStepEvent
    tracker = WorkspaceTracker()
    with node._cv:                       # what babble() sets before it switches babbling on
        node._babble_last = node._babble_steps + 3
        node._babble_workspace = tracker
    for step in range(1, 6):             # not learned: each is recorded as it is reported
        node._on_babble_step(convert.babble_step_to_msg(BabbleStepEvent(step, 0, False, False)))
    node._flush_step()
    assert tracker.next_step == 3
    assert node._babble_steps == 5       # every report still counts as heard


def test_a_babbling_step_is_recorded_with_its_reports_pixels_and_the_hand_of_its_stamp(
        node, tmp_path):
    """The report carries the hand's pixels of the step's frames (no hand_px while
    babbling); a learned step waits for the hand of its own stamp, which may come after the
    report, and is recorded with it, not with the hand of a later state."""
    from softarm_control.experiment.procedure import WorkspaceTracker
    from softarm_msgs.babble import BabbleStepEvent, format_view
    tracker = WorkspaceTracker(tmp_path / 'ws.csv')
    node._cameras = ['left', 'right']
    with node._cv:
        node._babble_last = node._babble_steps + 3
        node._babble_workspace = tracker
    view = {'left': (10.5, 20.25), 'right': (30.0, 40.0)}

    def hand(xyz, stamp):
        node._on_hand(convert.point_to_msg(np.array(xyz), stamp, 'world'))
    hand([0.1, 0.2, 0.3], 1000)                     # before its report
    node._on_babble_step(convert.babble_step_to_msg(
        BabbleStepEvent(1, 1000, True, False, format_view(view))))
    node._on_babble_step(convert.babble_step_to_msg(
        BabbleStepEvent(2, 2000, True, False, format_view({'left': (1.0, 2.0)}))))
    assert tracker.next_step == 1                   # step 2 waits for the hand of 2000
    hand([0.9, 0.9, 0.9], 1500)                     # a state in between: not its hand
    hand([0.4, 0.5, 0.6], 2000)
    assert tracker.next_step == 2
    node._on_babble_step(convert.babble_step_to_msg(BabbleStepEvent(3, 0, False, True)))
    assert tracker.next_step == 3                   # skipped, no view: recorded at once
    rows = [line.split(',') for line in (tmp_path / 'ws.csv').read_text().splitlines()]
    assert [float(v) for v in rows[0]] == [0, 0.1, 0.2, 0.3, 10.5, 20.25, 30.0, 40.0]
    assert [float(v) for v in rows[1]] == [1, 0.4, 0.5, 0.6]   # one camera: no pixels row
    assert [float(v) for v in rows[2]] == [2, 0.4, 0.5, 0.6]   # where the hand is now
    assert {c: [list(uv) for uv in v] for c, v in node.babble_hand_px.items()} == \
        {'left': [[10.5, 20.25], [1.0, 2.0]], 'right': [[30.0, 40.0]]}


def test_cameras_are_those_of_the_map_once_discovery_shows_them_all(node, monkeypatch):
    """Discovery shows topics one by one: a demo's practice once began with cameras ['left']
    of ['left', 'right']. The experiment waits until every camera of the map's order
    publishes target_px; at its deadline it goes on with those it sees, saying which not."""
    monkeypatch.setattr(node, '_map_cameras', lambda: ['left', 'right'])
    topic = 'geometry_msgs/msg/PointStamped'
    looks = [[('/camera/left/target_px', [topic])]] * 3 + \
        [[('/camera/left/target_px', [topic]), ('/camera/right/target_px', [topic])]]
    calls: list[int] = []

    def topics():
        calls.append(1)
        return looks[min(len(calls), len(looks)) - 1]
    monkeypatch.setattr(node, 'get_topic_names_and_types', topics)
    monkeypatch.setattr('time.sleep', lambda s: None)
    assert node._discover_cameras() == ['left', 'right'] and len(calls) == 4
    # the right camera never comes: the left one, at the deadline, with a warning
    warned: list[str] = []
    monkeypatch.setattr(node.get_logger(), 'warning', warned.append)
    monkeypatch.setattr(node, 'get_topic_names_and_types', lambda: looks[0])
    node.cfg.service_timeout_s = 0.05
    assert node._discover_cameras() == ['left']
    assert warned and "['right']" in warned[0]


def test_babbling_unsubscribes_what_only_reaching_needs_and_waits_for_the_match_again(
        node, monkeypatch):
    """While babbling, the node takes neither the final command nor any camera's target_px
    or hand_px (3 of the 5 messages a planar babbling step brought it; babble_step carries
    the hand's pixels). Subscribed again, it returns once a publisher of
    the final command has matched (the topic is volatile: a command sent before the match
    would be lost), and without one it says so after its bound instead of waiting on."""
    from std_msgs.msg import Float64MultiArray

    from softarm_control.ros.runtime import qos_profile
    from softarm_msgs import names, qos
    final = names.command_topic('planar').lstrip('/')
    node.cfg.stall_timeout_s = 10.0
    node._cameras = ['overhead']

    def topics() -> set[str]:
        return subscribed_topics(node)
    warnings: list[str] = []
    monkeypatch.setattr(node.get_logger(), 'warning', lambda m, **_: warnings.append(m))
    with spun(node):
        reaching = {final, names.pixel_point('overhead', 'target'),
                    names.pixel_point('overhead', 'hand')}
        node._subscribe_pixels()                    # as the experiment begins
        assert reaching <= topics()
        node._hear_reaching(False)
        assert not reaching & topics()
        assert names.SOFM_BABBLE_STEP in topics()   # what babbling is heard by

        monkeypatch.setattr(type(node), 'MATCH_TIMEOUT_S', 0.3)
        node._hear_reaching(True)                   # nobody publishes the final command
        assert reaching <= topics()
        assert warnings and 'no publisher matched' in warnings[-1], warnings

        node._hear_reaching(False)
        monkeypatch.setattr(type(node), 'MATCH_TIMEOUT_S', 30.0)
        pub = node.create_publisher(Float64MultiArray, final, qos_profile(qos.COMMAND))
        warnings.clear()
        node._hear_reaching(True)
        assert node._final_sub.get_publisher_count() == 1 and not warnings
        node.destroy_publisher(pub)
