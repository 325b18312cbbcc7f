"""The node's practice and the in-process practice are one: the same class, the same outcomes.

The `cerebellar_corrector` node object itself (built from a parameter file, in this process,
never spun) gets every input as the message the graph would bring (joint_states,
camera_info, pose, target/hand/wrist pixels, motor_command); its callbacks and its control
tick run on the simulated clock, and what it publishes on joint_command drives the simulated
arm. The in-process experiment's path (`PracticeLoop` driven by `SimulatedGraph`, built as
`experiment.cerebellar.run_variant` builds it) runs the same targets on a twin arm with the
same map, observer seed and cerebellar seed. Both must give identical outcomes (iterations,
reached, replayed, every observed delta, the final command) and identical practice reports
(the node's as published on `cerebellar_corrector/practice`, decoded). The camera's size is
a power of two, so pixels -> normalized r in the node is exact and the comparison can be.
"""

import contextlib

import numpy as np
import pytest
import rclpy
import yaml
from std_msgs.msg import Bool
from std_srvs.srv import SetBool

from helpers.ros_graph import next_domain_id
from softarm_control.experiment import cerebellar as cerebellar_experiment
from softarm_control.experiment.cerebellar import RecordingObserver, observed_extent, pixel_scale
from softarm_control.learning import practice
from softarm_control.learning.babbling import babble
from softarm_control.learning.cerebellum import Cerebellum
from softarm_control.learning.movement import ServoPostureCommand
from softarm_control.learning.practice import PracticeLoop, SimulatedGraph
from softarm_control.learning.sofm import MapConfig, MapDims, SensoryMotorMap
from softarm_control.learning.wrist_geometry import WristGeometry
from softarm_control.nodes import cerebellar_corrector
from softarm_control.params.cerebellar_corrector import load_corrector_config
from softarm_control.vision.observation import ProjectedObserver, denormalize_pixels
from softarm_core.paths import arm_config
from softarm_msgs import convert, names
from softarm_msgs.practice import PracticeEvent
from softarm_sim.arms import ArmConfig, make_arm, model_path, reachable_targets

pytestmark = pytest.mark.integration

ARM = ArmConfig(camera_width=512, camera_height=256)
TARGETS = 4


class _Capture:
    """Stands in for a publisher: keeps what the node publishes."""

    def __init__(self) -> None:
        self.msgs: list = []

    def publish(self, msg) -> None:
        self.msgs.append(msg)


class NodePath:
    """The corrector node as `SimulatedGraph`'s loop: each input becomes the message the node
    gets and goes to the node's own callback; `tick` runs the node's control tick and
    returns the last command the node published since the previous tick; a
    camera/skip_settle it published is the rest request `SimulatedGraph` skips frames for."""

    def __init__(self, node: cerebellar_corrector.CerebellarCorrectorNode, arm) -> None:
        self.node, self.arm, self.t = node, arm, 0
        self.commands, self.reports, self.skips = _Capture(), _Capture(), _Capture()
        node._pub, node._practice_pub, node._skip_pub = self.commands, self.reports, self.skips
        self._skipped = 0
        node._now_ns = lambda: self.t       # the node's clock is the simulated one
        self._sent = 0
        self._sizes = [(arm.camera(c).width, arm.camera(c).height) for c in arm.camera_names]
        for cam in arm.camera_names:
            c = arm.camera(cam)
            node._cameras.on_message(cam, convert.camera_info_to_msg(
                c.k, c.width, c.height, 0, names.optical_frame(cam)))
            node._on_pose(cam, convert.pose_to_msg(c.position, c.rotation, 0))

    @property
    def loop(self) -> PracticeLoop:
        return self.node._loop

    @property
    def outcomes(self):
        return self.loop.outcomes

    @property
    def phase(self) -> str:
        return self.loop.phase

    @property
    def max_iterations(self) -> int:
        return self.loop.max_iterations

    @max_iterations.setter
    def max_iterations(self, n: int) -> None:
        self.loop.max_iterations = n

    def restart(self, target, v_s, t) -> None:
        """As the experiment node does before each task: the stage off, the map answering a
        frame of the target (the node passes the answer through), then the stage on."""
        self.t = t
        assert self.node._on_enable(SetBool.Request(data=False), SetBool.Response()).success
        if target is not None:
            self.on_target(target, t)
            self.on_motor_command(v_s, t, answers=target)
        assert self.node._on_enable(SetBool.Request(data=True), SetBool.Response()).success

    def on_joint_states(self, position, velocity, t) -> None:
        self.t = t
        self.node._on_joint_states(convert.joint_state_to_msg(
            self.arm.joint_names, position, velocity, t))

    def on_motor_command(self, v_s, t, answers=None) -> None:
        """V_s on motor_command; with `answers` (the target r of the frame stamped t) also
        the map's stamped answer, as sofm_controller sends both."""
        self.t = t
        self.node._on_motor(convert.motor_to_msg(v_s))
        if answers is not None:
            self.node._on_answer(convert.answer_to_msg(v_s, t))

    def _pixels(self, obj: str, r, t) -> None:
        self.t = t
        for cam, uv in zip(self.arm.camera_names, denormalize_pixels(r, self._sizes)):
            self.node._on_pixel(obj, cam, convert.point_to_msg(
                np.array([uv[0], uv[1], 0.0]), t, names.optical_frame(cam)))

    def on_target(self, r, t) -> None:
        self._pixels('target', r, t)

    def on_hand(self, r, t) -> None:
        self._pixels('hand', r, t)

    def on_wrist(self, r) -> None:
        self._pixels('wrist', r, self.t)

    def take_rest_request(self) -> bool:
        """Whether the node published camera/skip_settle since the last call."""
        skipped, self._skipped = len(self.skips.msgs) != self._skipped, len(self.skips.msgs)
        return skipped

    def tick(self, t):
        self.t = t
        self.node._on_tick()
        msgs = self.commands.msgs
        if len(msgs) == self._sent:
            return None
        self._sent = len(msgs)
        return convert.motor_from_msg(msgs[-1], self.arm.n_motors, names.JOINT_COMMAND)


@pytest.fixture(scope='module')
def setup():
    arm = make_arm('planar', ARM)
    rec = RecordingObserver(ProjectedObserver(pixel_noise_px=0.0))
    smap = SensoryMotorMap(MapConfig(lattice=[8, 8], steps=600, seed=3),
                           MapDims('planar', 2, 3, 3))
    babble(arm, smap, rec, 600, np.random.default_rng(5), progress=False)
    extent = observed_extent(np.array(rec.hands), pixel_scale(arm))
    targets = reachable_targets(make_arm('planar', ARM), TARGETS, np.random.default_rng(11))
    return smap, extent, targets


def _practise_all(graph: SimulatedGraph, loop, arm, targets) -> list:
    """Every target practised, then every stored one replayed once (as run_variant does)."""
    outcomes = []
    for target in targets:
        arm.place_target(target)
        outcomes.append(graph.practise(loop))
    loop.max_iterations = 1
    for target, out in zip(targets, list(outcomes)):
        if out.reached:
            arm.place_target(target)
            outcomes.append(graph.practise(loop))
    return outcomes


@contextlib.contextmanager
def _corrector(path):
    """The corrector node built from `path` in this process (never spun), with its port."""
    rclpy.init(args=['--ros-args', '--params-file', str(path)], domain_id=next_domain_id())
    try:
        node = cerebellar_corrector.CerebellarCorrectorNode()
        try:
            yield node
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown()


def _params(extent: float, tmp_path, variant: str | None = None):
    """One parameter file for both paths: the arm's, with the workspace extent and shorter
    runs (and the variant, if given)."""
    tree = yaml.safe_load(arm_config('planar').read_text())
    params = tree['cerebellar_corrector']['ros__parameters']
    params.update(workspace_extent_px=float(extent), max_iterations=30)
    params['cerebellum']['seed'] = 4
    if variant is not None:
        params['cerebellum']['variant'] = variant
    path = tmp_path / 'planar.yaml'
    path.write_text(yaml.safe_dump(tree))
    return path


# the default reading, and the one that learns a Jacobian from the views it is given
@pytest.mark.heavy(15)
@pytest.mark.parametrize('variant', ['bipolar_best', 'jacobian_best'])
def test_node_and_in_process_practice_are_one_class_with_identical_outcomes(setup, tmp_path,
                                                                            variant):
    smap, extent, targets = setup
    path = _params(extent, tmp_path, variant)
    ccfg = load_corrector_config('planar', path)
    rates = cerebellar_experiment.graph_rates('planar', ccfg, path)
    assert ccfg.cerebellum.variant == variant

    # the in-process experiment's path
    arm = make_arm('planar', ARM)
    events: list[PracticeEvent] = []
    cb = Cerebellum(ccfg.cerebellum, arm.n_motors, extent, n_views=1, scale=pixel_scale(arm))
    loop = PracticeLoop(cb, WristGeometry.for_arm(arm, model_path('planar'), ccfg.wrist_joint),
                        ccfg.movement, ccfg.max_iterations, events.append,
                        hold=ServoPostureCommand.for_model(model_path('planar'), arm.joint_names))
    in_process = _practise_all(SimulatedGraph(arm, ProjectedObserver(pixel_noise_px=0.1, seed=7), smap.reach, rates),
                               loop, arm, targets)

    # the node's path: the node object, its callbacks and tick, on identical inputs
    node_arm = make_arm('planar', ARM)
    with _corrector(path) as node:
        port = NodePath(node, node_arm)
        # the node builds its loop on its first V_s (calibration and encoders known)
        port.on_joint_states(node_arm.joint_angles(), node_arm.joint_velocities(), 0)
        port.on_motor_command(np.full(node_arm.n_motors, 0.5), 0)
        assert type(node._loop) is PracticeLoop
        port.commands.msgs.clear()
        port._sent = 0
        graph = SimulatedGraph(node_arm, ProjectedObserver(pixel_noise_px=0.1, seed=7), smap.reach, rates)
        by_node = _practise_all(graph, port, node_arm, targets)
        node_events = [convert.practice_from_msg(m) for m in port.reports.msgs]

    # one class: the node module, the experiment and the driver use the same object
    assert cerebellar_corrector.PracticeLoop is practice.PracticeLoop
    assert cerebellar_experiment.PracticeLoop is practice.PracticeLoop
    # identical outcomes, exactly
    assert len(by_node) == len(in_process) > TARGETS, [o.reached for o in in_process]
    assert any(o.iterations > 1 for o in in_process), 'nothing was practised'
    for a, b in zip(in_process, by_node):
        assert (a.reached, a.iterations, a.replayed) == (b.reached, b.iterations, b.replayed)
        assert a.deltas == b.deltas and a.final_delta == b.final_delta
        assert a.initial_delta == b.initial_delta
        np.testing.assert_array_equal(a.command, b.command)
    np.testing.assert_array_equal(arm.joint_angles(), node_arm.joint_angles())
    # the node's reports are the loop's events
    assert node_events == events


class _TargetSeenOnce:
    """The observer, but the target is seen in one frame per task only: the arm, once at
    the map's answer V_s, hides it from the camera for the rest of the task."""

    def __init__(self, observer) -> None:
        self.observer, self.looks = observer, 0

    def observe(self, arm, obj):
        if obj == 'target':
            self.looks += 1
            if self.looks > 1:
                return None
        return self.observer.observe(arm, obj)


def test_node_switched_on_begins_the_answered_task_though_no_target_frame_follows(setup,
                                                                                    tmp_path):
    """The SoftArm graph test hung here: the map answered the target, the arm went to V_s and
    hid the target from a camera, and the corrector, switched on, waited for a V_s that no
    frame would bring. Switched on, it begins the answered task at once and practises it to
    an outcome on the hand's frames alone."""
    smap, extent, targets = setup
    path = _params(extent, tmp_path)
    arm = make_arm('planar', ARM)
    rates = cerebellar_experiment.graph_rates('planar', load_corrector_config('planar', path),
                                              path)
    with _corrector(path) as node:
        port = NodePath(node, arm)
        port.on_joint_states(arm.joint_angles(), arm.joint_velocities(), 0)
        port.on_motor_command(np.full(arm.n_motors, 0.5), 0)
        observer = _TargetSeenOnce(ProjectedObserver(pixel_noise_px=0.1, seed=7))
        graph = SimulatedGraph(arm, observer, smap.reach, rates)
        for target in targets[:2]:
            arm.place_target(target)
            observer.looks = 0
            out = graph.practise(port)      # raises when no outcome comes in bound
            assert observer.looks > 1       # frames came, none showing the target
            assert out.iterations >= 0 and np.isfinite(out.final_delta)
        events = [convert.practice_from_msg(m) for m in port.reports.msgs]
        assert [e.kind for e in events].count('started') == 2
        assert [e.kind for e in events].count('outcome') == 2


def test_babbling_commands_begin_no_task_when_switched_on(setup, tmp_path):
    """What the map sends while babbling answers no target: switched on afterwards, the node
    waits for the map's answer to a target; switched on again, it keeps that task."""
    smap, extent, targets = setup
    path = _params(extent, tmp_path)
    arm = make_arm('planar', ARM)
    with _corrector(path) as node:
        port = NodePath(node, arm)
        port.on_joint_states(arm.joint_angles(), arm.joint_velocities(), 0)
        port.on_target(np.full(2, 0.5), 0)
        node._on_babbling(Bool(data=True))
        port.on_motor_command(np.full(arm.n_motors, 0.4), 1)
        node._on_babbling(Bool(data=False))
        assert node._on_enable(SetBool.Request(data=True), SetBool.Response()).success
        assert node._loop is None or node._loop.session is None
        assert not port.reports.msgs
        port.on_target(np.full(2, 0.5), 2)
        port.on_motor_command(np.full(arm.n_motors, 0.6), 2)     # the map's answer
        session, tasks = node._loop.session, node._loop.tasks
        assert session is not None
        # switched on again while on: the task in flight goes on, not begun again
        assert node._on_enable(SetBool.Request(data=True), SetBool.Response()).success
        assert node._loop.session is session and node._loop.tasks == tasks


def test_stereo_node_judges_delta_between_triangulated_points_as_in_process(tmp_path):
    """The experiment gives the corrector both extents after babbling; with two cameras the
    node measures delta between triangulated points against workspace_extent_m, the delta
    the in-process practice measures (experiment.cerebellar: metric = world_point), not
    in pixels; set back to 0 it judges in the images again."""
    tree = yaml.safe_load(arm_config('softarm').read_text())
    params = tree['cerebellar_corrector']['ros__parameters']
    params.update(workspace_extent_px=900.0, workspace_extent_m=1.7)
    path = tmp_path / 'softarm.yaml'
    path.write_text(yaml.safe_dump(tree))
    arm = make_arm('softarm')
    ccfg = load_corrector_config('softarm', path)
    geometry = WristGeometry.for_arm(arm, model_path('softarm'), ccfg.wrist_joint)
    in_process = Cerebellum(ccfg.cerebellum, arm.n_motors, 1.7, n_views=2,
                            scale=pixel_scale(arm), metric=geometry.world_point)
    observer = ProjectedObserver()
    hand = observer.observe(arm, 'hand')
    target = hand + np.array([0.01, -0.004, 0.012, 0.002])     # a few pixels off, in depth too
    expected = in_process.delta(target, hand)
    world = np.linalg.norm(geometry.world_point(target) - geometry.world_point(hand)) / 1.7
    assert expected == pytest.approx(world) and 0 < expected < 0.1
    with _corrector(path) as node:
        port = NodePath(node, arm)
        port.on_joint_states(arm.joint_angles(), arm.joint_velocities(), 0)
        port.on_motor_command(np.full(arm.n_motors, 0.5), 0)
        assert node._cb is not None and node._cb.extent == 1.7
        assert node._cb.delta(target, hand) == pytest.approx(expected, rel=1e-6)   # calibration via messages
        assert node._on_set_parameters([rclpy.parameter.Parameter(
            'workspace_extent_m', value=0.0)]).successful
        port.on_motor_command(np.full(arm.n_motors, 0.45), 1)    # the loop is rebuilt
        assert node._cb.metric is None and node._cb.extent == 900.0
        assert node._cb.delta(target, hand) != pytest.approx(expected, rel=1e-3)
