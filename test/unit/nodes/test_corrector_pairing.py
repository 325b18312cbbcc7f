"""The corrector pairs each V_s with the target it answers (node built in-process, no graph).

The map answers every target frame on motor_command (no stamp) and, stamped with that frame,
on sofm_controller/answer. Under load its answers lag the frames: a suite run on a busy
machine began a task with the new target's view and the V_s that answered the one before
(the practice then went from 5.9 % to 21.8 %). With stamped answers:
- switched on, the corrector begins from a view and the V_s that answered that very frame;
- practising, a V_s still in flight from before the target moved begins no task; the answer
  to a frame of the moved target does, whichever of the answer and the view came first;
- without any stamped answer (a map node of one's own) a V_s still begins the task.
"""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
import yaml
from std_srvs.srv import SetBool

from helpers.ros_graph import next_domain_id
from softarm_control.learning.practice import TARGET_MOVED_FRAMES
from softarm_core.paths import arm_config
from softarm_msgs import convert, names

EXTENT_PX = 400.0
OLD_V, NEW_V = np.array([0.2, 0.4, 0.6]), np.array([0.7, 0.5, 0.3])
OLD_UV, NEW_UV = np.array([200.0, 150.0]), np.array([420.0, 330.0])     # far apart (px)


@pytest.fixture
def node(tmp_path):
    from softarm_control.nodes.cerebellar_corrector import CerebellarCorrectorNode
    tree = yaml.safe_load(arm_config('planar').read_text())
    tree['cerebellar_corrector']['ros__parameters']['workspace_extent_px'] = EXTENT_PX
    path = tmp_path / 'planar.yaml'
    path.write_text(yaml.safe_dump(tree))
    rclpy.init(args=['node', '--ros-args', '--params-file', str(path)],
               domain_id=next_domain_id())
    n = None
    try:
        n = CerebellarCorrectorNode()
        n._pub.publish = lambda msg: None       # no graph: nothing to send to
        n._practice_pub.publish = lambda msg: None
        n._skip_pub.publish = lambda msg: None
        for cam in n.cfg.cameras:
            n._cameras.on_message(cam, convert.camera_info_to_msg(
                np.array([[500.0, 0, 320], [0, 500, 240], [0, 0, 1]]), 640, 480, 0,
                names.optical_frame(cam)))
        yield n
    finally:
        if n is not None:
            n.destroy_node()
        rclpy.shutdown()


def _target(node, uv: np.ndarray, stamp: int) -> None:
    for cam in node.cfg.cameras:
        node._on_pixel('target', cam, convert.point_to_msg(
            np.array([uv[0], uv[1], 0.0]), stamp, names.optical_frame(cam)))


def _motor(node, v: np.ndarray) -> None:
    node._on_motor(convert.motor_to_msg(v))


def _answer(node, v: np.ndarray, stamp: int) -> None:
    node._on_answer(convert.answer_to_msg(v, stamp))


def _enable(node, on: bool) -> None:
    assert node._on_enable(SetBool.Request(data=on), SetBool.Response()).success


def test_switched_on_it_begins_from_the_v_s_that_answered_its_view(node):
    _enable(node, False)
    _target(node, OLD_UV, 1)
    _motor(node, OLD_V)
    _answer(node, OLD_V, 1)
    _target(node, NEW_UV, 2)                 # the target moved; the map's answer lags
    _motor(node, OLD_V)                      # an answer to frame 1 arriving late
    _enable(node, True)
    loop = node._loop
    assert loop.tasks == 1
    np.testing.assert_array_equal(loop.session.v_s, OLD_V)
    # the view frame 1 showed, not the newest one: the pair is the map's own
    assert loop.cb.delta(loop.session.target, node._views[1]) == 0.0


def test_practising_a_late_answer_to_the_old_target_begins_no_task(node):
    _target(node, OLD_UV, 1)
    _answer(node, OLD_V, 1)
    _motor(node, OLD_V)
    loop = node._loop
    assert loop.tasks == 1
    for k in range(TARGET_MOVED_FRAMES):     # the target moved
        _target(node, NEW_UV, 10 + k)
    assert loop.session is None
    _motor(node, OLD_V)                      # in flight from before: no stamp, held only
    _answer(node, OLD_V, 1)                  # its stamped answer, to frame 1
    assert loop.session is None and loop.tasks == 1
    _answer(node, NEW_V, 20)                 # an answer that comes before its frame...
    assert loop.session is None
    _target(node, NEW_UV, 20)                # ...pairs with it when the frame comes
    _motor(node, NEW_V)
    assert loop.tasks == 2
    np.testing.assert_array_equal(loop.session.v_s, NEW_V)


def test_without_stamped_answers_a_v_s_begins_the_task(node):
    _target(node, OLD_UV, 1)
    _motor(node, OLD_V)
    assert node._loop.tasks == 1
    np.testing.assert_array_equal(node._loop.session.v_s, OLD_V)
