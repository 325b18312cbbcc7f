"""The one practice loop (`PracticeLoop`): on a fake clock with a fake arm that rests where it is
commanded and a camera that sees r_hand = A u, and on the simulated planar arm through the
in-process driver (`SimulatedGraph`): it practises to delta-hat, stops in place, stores,
replays a stored task on its first try (also after a save/load with the map), averages the
frames at rest, survives a hand out of view, ends a keeps-best variant on its best posture,
and reports every event."""

from dataclasses import dataclass

import numpy as np
import pytest

from softarm_control.experiment.cerebellar import RecordingObserver, observed_extent, pixel_scale
from softarm_control.learning.babbling import babble
from softarm_control.learning.cerebellum import (
    VARIANT_NAMES,
    Cerebellum,
    CerebellumConfig,
    Movement,
)
from softarm_control.learning.movement import (
    Interpolation,
    MovementConfig,
    ServoPostureCommand,
    move_to,
)
from softarm_control.learning.practice import (
    TARGET_MOVED_FRAMES,
    GraphRates,
    PracticeLoop,
    RestDetector,
    SimulatedGraph,
)
from softarm_control.learning.sofm import MapConfig, MapDims, SensoryMotorMap
from softarm_control.learning.task_memory import MemoryFileError, load_memory, save_with_map
from softarm_control.learning.wrist_geometry import WristGeometry
from softarm_control.vision.observation import ProjectedObserver
from softarm_core.config import ConfigError
from softarm_msgs.practice import PracticeEvent
from softarm_sim.arms import make_arm, model_path, reachable_targets

A = np.array([[0.6, 0.3, 0.1], [-0.2, 0.5, 0.3]])
MS = 1_000_000


# --- on a fake clock -----------------------------------------------------------------------

def _fake_cb(variant: str = 'bipolar_best', **kw) -> Cerebellum:
    cfg = CerebellumConfig(**{'variant': variant, 'kappa': [0.05], 'delta_hat': 0.01,
                              'seed': 3, **kw})
    return Cerebellum(cfg, 3, extent=1.0)


def _run(loop: PracticeLoop, r_target: np.ndarray, v_s: np.ndarray, t0: int,
         max_ms: int = 400_000, hand=None) -> tuple[int, np.ndarray]:
    """Feed the loop every 10 ms: joint states at rest, the target and the map's V_s, the
    hand at A u of the last command (or hand(command, t), None = out of view), until the
    task's outcome."""
    command = v_s
    before = len(loop.outcomes)
    for t in range(t0, t0 + max_ms * MS, 10 * MS):
        loop.on_joint_states(np.zeros(3), np.zeros(3), t)     # the fake arm is always at rest
        loop.on_target(r_target, t)
        loop.on_motor_command(v_s, t)
        seen = A @ command if hand is None else hand(command, t)
        if seen is not None:
            loop.on_hand(seen, t)
        loop.on_wrist(np.zeros(2))
        out = loop.tick(t)
        if out is not None:
            command = out
        if len(loop.outcomes) > before:
            assert loop.phase == 'done'
            return t, command
    raise AssertionError(f'no outcome; phase {loop.phase}')


def test_loop_practises_stores_and_replays_and_reports_every_event():
    cb = _fake_cb()
    events: list[PracticeEvent] = []
    loop = PracticeLoop(cb, None, MovementConfig(duration_s=0.1), 200, events.append,
                        RestDetector(hold_ns=20 * MS))
    v_s = np.full(3, 0.5)
    u_star = v_s + np.array([0.04, -0.03, 0.02])
    r_target = A @ u_star
    t, command = _run(loop, r_target, v_s, 0)
    out = loop.outcomes[-1]
    assert out.reached and not out.replayed and out.iterations >= 1
    assert np.linalg.norm(A @ command - r_target) <= 0.01
    np.testing.assert_array_equal(out.command, command)
    assert out.final_delta <= 0.01 < out.initial_delta
    assert len(out.deltas) == out.iterations and out.deltas[-1] == out.final_delta
    assert len(cb.memory) == 1
    # the reports: started, one per iteration with its observed delta, the outcome
    kinds = [e.kind for e in events]
    assert kinds == ['started'] + ['iteration'] * out.iterations + ['outcome']
    its = [e for e in events if e.kind == 'iteration']
    assert [e.iteration for e in its] == list(range(1, out.iterations + 1))
    assert [e.delta for e in its] == out.deltas
    assert [e.reached for e in its] == [False] * (out.iterations - 1) + [True]
    end = events[-1]
    assert (end.reached, end.iteration, end.delta, end.replayed) == \
        (True, out.iterations, out.final_delta, False)
    assert {e.task for e in events} == {1} and all(e.delta_hat == 0.01 for e in events)
    assert [e.stamp_ns for e in events] == sorted(e.stamp_ns for e in events)
    # another target, then the first again: a stored task, one iteration, same command
    _run(loop, A @ (v_s + 0.05), v_s, t + MS)
    events.clear()
    _t2, command2 = _run(loop, r_target, v_s, t + 800_000 * MS)
    assert loop.outcomes[-1].reached and loop.outcomes[-1].replayed
    assert loop.outcomes[-1].iterations == 1
    np.testing.assert_allclose(command2, command)
    assert events[0].kind == 'started' and events[0].replayed and events[0].task == 3


def test_only_a_target_that_stays_moved_is_a_new_task():
    """Target frames beyond the task tolerance start a new task only TARGET_MOVED_FRAMES in a
    row (a noisy frame does not throw the practice away)."""
    loop = PracticeLoop(_fake_cb(), None, MovementConfig(), 10, rest=RestDetector())
    v_s = np.full(3, 0.5)
    r = A @ v_s + 0.1
    far = r + 0.05                  # 5 % of the extent away; the tolerance is 0.5 %
    loop.on_target(r, 0)
    loop.on_motor_command(v_s, 0)
    first = loop.session
    for k in range(1, TARGET_MOVED_FRAMES):
        loop.on_target(far, k)
        loop.on_target(r, k)        # back: the count starts again
        loop.on_motor_command(v_s, k)
        assert loop.session is first and loop.tasks == 1
    for k in range(TARGET_MOVED_FRAMES - 1):
        loop.on_target(far, 10 + k)
        loop.on_motor_command(v_s, 10 + k)
        assert loop.session is first
    loop.on_target(far, 20)
    loop.on_motor_command(v_s, 20)
    assert loop.session is not first and loop.tasks == 2
    np.testing.assert_array_equal(loop.target, far)


def test_an_answer_to_the_target_before_begins_no_task_of_the_moved_one():
    """Under load the map lags: once the target has moved, a V_s that answers the target
    before may still arrive. Given what each V_s answers, the loop begins the moved target's
    task only from an answer to it; a V_s given without `answers` (begin=False) is only held."""
    loop = PracticeLoop(_fake_cb(), None, MovementConfig(), 10, rest=RestDetector())
    old_v, new_v = np.full(3, 0.5), np.full(3, 0.3)
    old_r, new_r = A @ old_v + 0.1, A @ new_v + 0.1
    loop.on_target(old_r, 0)
    loop.on_motor_command(old_v, 0, answers=old_r)
    assert loop.tasks == 1
    for k in range(TARGET_MOVED_FRAMES):
        loop.on_target(new_r, 1 + k)
    assert loop.session is None                      # moved: the next answer to it begins
    loop.on_motor_command(old_v, 10, answers=old_r)  # in flight from before the move
    loop.on_motor_command(old_v, 11, begin=False)
    assert loop.session is None and loop.tasks == 1
    np.testing.assert_array_equal(loop.v_s, old_v)   # held (passed through), not practised
    loop.on_motor_command(new_v, 12, answers=new_r + 0.001)   # a noisy frame of the new one
    assert loop.tasks == 2
    np.testing.assert_array_equal(loop.session.v_s, new_v)
    np.testing.assert_array_equal(loop.session.target, new_r)


def test_noisy_target_frames_refine_the_task_and_never_restart_it():
    """Target frames scattered about the target by noise like the SoftArm's triangulated
    depth (about half the task tolerance along one axis) keep one task for half an hour of
    frames, and its target tends to their mean; frames that moved away start a new one."""
    cb = _fake_cb()
    loop = PracticeLoop(cb, None, MovementConfig(), 10, rest=RestDetector())
    v_s = np.full(3, 0.5)
    true = np.array([0.4, 0.6])
    rng = np.random.default_rng(0)
    noise = np.array([0.52, 0.2]) * cb.cfg.task_tolerance     # 4.4 mm and 1.6 mm of 8.4 mm
    frames = true + rng.normal(size=(20_000, 2)) * noise      # 33 min at 10 Hz
    beyond = np.mean([cb.delta(frames[0], f) > cb.cfg.task_tolerance for f in frames])
    assert beyond > 0.05                         # single frames beyond it are common
    for k, f in enumerate(frames):
        loop.on_target(f, k)
        loop.on_motor_command(v_s, k)
    assert loop.tasks == 1
    assert cb.delta(true, loop.target) < 0.5 * noise.max()           # a mean, not one frame
    np.testing.assert_array_equal(loop.session.target, loop.target)  # psi is judged on it
    moved = true + 0.05
    for k in range(TARGET_MOVED_FRAMES):
        loop.on_target(moved + rng.normal(size=2) * noise, 30_000 + k)
    loop.on_motor_command(v_s, 30_010)
    assert loop.tasks == 2 and cb.delta(moved, loop.target) < cb.cfg.task_tolerance


def test_the_map_alone_within_delta_hat_takes_no_iteration():
    cb = _fake_cb()
    events: list[PracticeEvent] = []
    loop = PracticeLoop(cb, None, MovementConfig(), 10, events.append,
                        RestDetector(hold_ns=20 * MS))
    v_s = np.full(3, 0.5)
    _run(loop, A @ v_s + 0.002, v_s, 0)
    out = loop.outcomes[-1]
    assert (out.reached, out.iterations, out.deltas) == (True, 0, [])
    assert [e.kind for e in events] == ['started', 'outcome']
    assert len(cb.memory) == 1        # v_c = 0 stored


def test_psi_at_rest_is_checked_on_the_mean_of_rest_frames():
    """Frames alternate 0.02 either side of the target: no single frame is within delta-hat
    (0.01), the mean of three is (0.0067): done on the map's movement, no iteration."""
    for rest_frames, reached_at_once in ((3, True), (1, False)):
        loop = PracticeLoop(_fake_cb(), None, MovementConfig(rest_frames=rest_frames), 1,
                            rest=RestDetector(hold_ns=20 * MS))
        v_s = np.full(3, 0.5)
        offset = np.array([0.02, 0.0])

        def hand(_command, t):
            return A @ v_s + (offset if (t // (10 * MS)) % 2 else -offset)

        _run(loop, A @ v_s, v_s, 0, max_ms=20_000, hand=hand)
        out = loop.outcomes[-1]
        assert (out.iterations == 0) is reached_at_once, (rest_frames, out)


def test_stop_margin_practises_below_delta_hat():
    """The map alone ends 0.9 % off (delta-hat 1 %): done at once without a margin; with
    stop_margin 0.2 psi needs 0.8 %, so the practice moves and ends truly below it."""
    v_s = np.full(3, 0.5)
    r_target = A @ v_s + np.array([0.009, 0.0])
    for margin, at_once in ((0.0, True), (0.2, False)):
        loop = PracticeLoop(_fake_cb(stop_margin=margin), None, MovementConfig(duration_s=0.1),
                            300, rest=RestDetector(hold_ns=20 * MS))
        _t, command = _run(loop, r_target, v_s, 0, max_ms=2_000_000)
        out = loop.outcomes[-1]
        assert out.reached and (out.iterations == 0) is at_once, (margin, out)
        assert np.linalg.norm(A @ command - r_target) <= (1 - margin) * 0.01 + 1e-12


def test_a_second_look_at_rest_refuses_a_lucky_first_view():
    """The map alone ends 1.5 % off (delta-hat 1 %), but the camera's noise puts the hand on
    the target in the frames of the first view at rest (t < 60 ms): one look takes that for
    success; confirm_looks 2 looks again on fresh frames, sees 1.5 %, and practises until
    the hand is truly within delta-hat."""
    v_s = np.full(3, 0.5)
    r_target = A @ v_s + np.array([0.015, 0.0])

    def hand(command, t):
        return r_target.copy() if t < 60 * MS else A @ command

    for looks in (1, 2):
        loop = PracticeLoop(_fake_cb(), None, MovementConfig(duration_s=0.1, confirm_looks=looks),
                            300, rest=RestDetector(hold_ns=20 * MS))
        _t, command = _run(loop, r_target, v_s, 0, max_ms=2_000_000, hand=hand)
        out = loop.outcomes[-1]
        true = np.linalg.norm(A @ command - r_target)
        assert out.reached
        if looks == 1:      # misled: "reached" with the map alone, truly 1.5 % off
            assert out.iterations == 0 and true == pytest.approx(0.015)
        else:
            assert out.iterations >= 1 and true <= 0.01


def test_margin_and_looks_are_validated():
    with pytest.raises(ConfigError, match='stop_margin'):
        CerebellumConfig(stop_margin=1.0).validate()
    with pytest.raises(ConfigError, match='confirm_looks'):
        MovementConfig(confirm_looks=0).validate()


def test_hand_out_of_view_is_a_blind_try_not_a_hang():
    events: list[PracticeEvent] = []
    loop = PracticeLoop(_fake_cb('signed'), None, MovementConfig(duration_s=0.1), 3,
                        events.append, RestDetector(hold_ns=20 * MS, timeout_ns=300 * MS))
    v_s = np.full(3, 0.5)
    _run(loop, A @ v_s + 0.1, v_s, 0, max_ms=60_000, hand=lambda c, t: None)
    out = loop.outcomes[-1]
    assert not out.reached and out.iterations == 3
    assert out.final_delta == np.inf and out.deltas == [np.inf] * 3
    assert events[-1].kind == 'outcome' and events[-1].delta == np.inf


@pytest.mark.parametrize('variant', VARIANT_NAMES)
def test_every_variant_practises_to_an_outcome(variant):
    for adaptive in (False, True):
        cb = _fake_cb(variant, adaptive_kappa=adaptive)
        loop = PracticeLoop(cb, None, MovementConfig(duration_s=0.1), 300,
                            rest=RestDetector(hold_ns=20 * MS))
        v_s = np.full(3, 0.5)
        r_target = A @ (v_s + np.array([0.03, -0.02, 0.01]))
        _t, command = _run(loop, r_target, v_s, 0, max_ms=2_000_000)
        out = loop.outcomes[-1]
        assert 1 <= out.iterations <= 300
        assert out.reached == (out.final_delta <= 0.01), out
        np.testing.assert_allclose(np.linalg.norm(A @ command - r_target), out.final_delta)


def test_a_keeps_best_variant_gives_up_on_its_best_posture():
    """Too few iterations to reach: signed_best and bipolar_best go back to the best
    command found and observe there; signed ends where its last movement ended."""
    v_s = np.full(3, 0.5)
    r_target = A @ (v_s + np.array([0.2, -0.2, 0.2]))
    for variant in ('signed_best', 'bipolar_best', 'signed'):
        cb = _fake_cb(variant, kappa=[0.02])
        loop = PracticeLoop(cb, None, MovementConfig(duration_s=0.1), 4,
                            rest=RestDetector(hold_ns=20 * MS))
        _t, command = _run(loop, r_target, v_s, 0)
        out = loop.outcomes[-1]
        assert not out.reached and out.iterations == 4
        observed = float(np.linalg.norm(A @ command - r_target))
        assert out.final_delta == pytest.approx(observed)
        if cb.variant.keeps_best:
            np.testing.assert_allclose(command, loop.session.best_command)
            assert out.final_delta == pytest.approx(min([out.initial_delta, *out.deltas]))
        else:
            assert out.final_delta == out.deltas[-1]


@dataclass
class _Scripted:
    """A practice whose one movement runs from `start` to `goal` and whose psi is `check`."""

    start: np.ndarray
    goal: np.ndarray
    check: object
    iterations: int = 0
    stored: object = None
    v_s: np.ndarray | None = None
    finished: tuple | None = None

    def start_command(self):
        return self.start

    def next_goal(self, gamma, delta, hand=None):
        self.iterations += 1
        return Movement(self.start, self.goal, 0, np.zeros(3))

    def finish(self, reached, fraction, command, delta, hand=None):
        self.finished = (reached, fraction, command.copy())

    def retarget(self, target):
        pass


# --- on the simulated planar arm, through the in-process driver ---------------------------

@pytest.fixture(scope='module')
def planar():
    arm = make_arm('planar')
    observer = ProjectedObserver(pixel_noise_px=0.0)
    rec = RecordingObserver(observer)
    smap = SensoryMotorMap(MapConfig(lattice=[8, 8], steps=600, seed=3),
                           MapDims('planar', 2, 3, 3))
    babble(arm, smap, rec, 600, np.random.default_rng(5), progress=False)
    scale = pixel_scale(arm)
    extent = observed_extent(np.array(rec.hands), scale)
    targets = reachable_targets(make_arm('planar'), 4, np.random.default_rng(11))
    geometry = WristGeometry.for_arm(arm, model_path('planar'))
    hold = ServoPostureCommand.for_model(model_path('planar'), arm.joint_names)
    return arm, observer, smap, scale, extent, targets, geometry, hold


def _cerebellum(planar, **kw) -> Cerebellum:
    arm, _, _, scale, extent, *_ = planar
    cfg = CerebellumConfig(**{'variant': 'bipolar_best', 'kappa': [0.1], 'delta_hat': 0.01,
                              'seed': 2, **kw})
    return Cerebellum(cfg, arm.n_motors, extent, scale=scale)


def test_interpolation_is_linear_in_time_and_holds_the_goal():
    path = Interpolation(np.zeros(2), np.array([1.0, 0.5]), t0_ns=100, duration_ns=1000)
    np.testing.assert_allclose(path.at(600), [0.5, 0.25])
    np.testing.assert_allclose(path.at(5000), [1.0, 0.5])
    np.testing.assert_allclose(path.at(0), [0.0, 0.0])
    assert path.done(1100) and not path.done(1099)


def test_movement_stops_in_place_when_psi_is_one(planar):
    """A scripted movement start -> goal with psi = 1 near the midpoint: the loop stops
    there and holds the posture (the arm does not go on to the goal)."""
    arm, observer, smap, scale, extent, _, geometry, hold = planar
    start, goal = np.full(3, 0.3), np.full(3, 0.7)
    move_to(arm, goal)
    r_goal = observer.observe(arm, 'hand')
    arm.place_target(arm.marker_positions()['hand'])   # far from the start: practice begins
    move_to(arm, start + 0.5 * (goal - start))
    r_mid = observer.observe(arm, 'hand')
    move_to(arm, start)
    script = _Scripted(start, goal, lambda r: bool(np.linalg.norm(r - r_mid) < 0.01))
    cb = _cerebellum(planar)
    cb.begin = lambda target, v_s: script          # the scripted practice
    loop = PracticeLoop(cb, geometry, MovementConfig(duration_s=2.0), 1, hold=hold)
    graph = SimulatedGraph(arm, observer, lambda r: start, GraphRates())
    out = graph.practise(loop)
    reached, fraction, command = script.finished
    assert out.reached and reached and 0.3 < fraction < 0.8, script.finished
    np.testing.assert_allclose(out.command, command)
    assert np.linalg.norm(observer.observe(arm, 'hand') - r_mid) < 0.01
    assert np.linalg.norm(observer.observe(arm, 'hand') - r_goal) > 0.05   # it did not go on


def test_practice_lowers_the_error_and_a_stored_task_replays_first_try(planar, tmp_path):
    arm, observer, smap, _, _, targets, geometry, hold = planar
    cb = _cerebellum(planar)
    mcfg = MovementConfig()
    events: list[PracticeEvent] = []
    loop = PracticeLoop(cb, geometry, mcfg, 100, events.append, hold=hold)
    graph = SimulatedGraph(arm, observer, smap.reach, GraphRates())
    reached, befores, afters = [], [], []
    for target in targets:
        arm.place_target(target)
        move_to(arm, smap.reach(observer.observe(arm, 'target')))
        before = np.linalg.norm(arm.marker_positions()['hand'] - target)
        out = graph.practise(loop)
        after = np.linalg.norm(arm.marker_positions()['hand'] - target)
        befores.append(before)
        afters.append(after)
        reached.append((target, out))
    # bipolar_best ends on its best posture: never worse; on average far better
    assert all(a <= b + 1e-3 for a, b in zip(afters, befores)), (befores, afters)
    assert np.mean(afters) < 0.5 * np.mean(befores), (befores, afters)
    stored = [(t, o) for t, o in reached if o.reached]
    assert len(stored) >= 2, [o.iterations for _, o in reached]
    assert len(cb.memory) == len(stored)
    assert sum(e.kind == 'outcome' for e in events) == len(targets)
    loop.max_iterations = 1
    for target, _ in stored:       # the same targets again: one movement each
        arm.place_target(target)
        again = graph.practise(loop)
        assert again.replayed and again.reached and again.iterations == 1

    path = save_with_map(smap, cb, tmp_path / 'map.npz')
    assert SensoryMotorMap.load(path, arm='planar').n_neurons == smap.n_neurons
    loaded = load_memory(path, 'planar')
    assert loaded is not None and len(loaded.memory) == len(cb.memory)
    np.testing.assert_array_equal(loaded.cset.phi, cb.cset.phi)
    loop = PracticeLoop(loaded, geometry, mcfg, 1, hold=hold)
    for target, _ in stored:
        arm.place_target(target)
        again = graph.practise(loop)
        assert again.replayed and again.reached and again.iterations == 1
    with pytest.raises(MemoryFileError, match='arm'):
        load_memory(path, 'limb3d')


def test_memory_file_errors(planar, tmp_path):
    _, _, smap, *_ = planar
    plain = smap.save(tmp_path / 'plain.npz')
    assert load_memory(plain, 'planar') is None          # a map without a memory
    bad = tmp_path / 'bad.npz'
    bad.write_bytes(plain.read_bytes()[:100])
    with pytest.raises(MemoryFileError, match='truncated'):
        load_memory(bad, 'planar')
    with pytest.raises(MemoryFileError, match='no such'):
        load_memory(tmp_path / 'none.npz', 'planar')


class _Watching:
    """An observer that notes, for every frame, the loop's phase and whether the arm was
    still (the settle criterion) when the frame was taken."""

    def __init__(self, inner, loop: PracticeLoop) -> None:
        self.inner, self.loop, self.frames = inner, loop, []

    def observe(self, arm, obj):
        if obj == 'hand':
            self.frames.append((self.loop.phase, arm.is_still()))
        return self.inner.observe(arm, obj)


@pytest.mark.parametrize('skip', [True, False])
def test_the_simulated_graph_skips_the_frames_of_an_arm_settling_into_a_rest(planar, skip):
    """As the simulator does on camera/skip_settle: in a rest, no frame until the arm is
    still; without the skip the same practice is shown the arm settling."""
    _, observer, smap, _, _, targets, geometry, hold = planar
    arm = make_arm('planar')
    loop = PracticeLoop(_cerebellum(planar), geometry, MovementConfig(), 4, hold=hold)
    watch = _Watching(observer, loop)
    graph = SimulatedGraph(arm, watch, smap.reach, GraphRates(skip_settle=skip))
    arm.place_target(targets[1])
    move_to(arm, smap.reach(observer.observe(arm, 'target')))
    out = graph.practise(loop)
    assert out.iterations >= 1 and np.isfinite(out.final_delta)
    in_rests = [still for phase, still in watch.frames
                if phase in ('settle_map', 'to_start', 'confirm', 'settle_end', 'to_best')]
    assert in_rests
    if skip:
        assert all(in_rests), f'{in_rests.count(False)} frames of a settling arm'
    else:
        assert not all(in_rests)


def test_a_rest_begins_at_the_end_of_its_hold_and_takes_the_frame_taken_then():
    """Joint states come seldom while the simulator runs through a settle: the rest began
    when the hold after the first slow state ended, not when the loop noticed, and a hand
    frame taken at that instant is a frame at rest."""
    rest = RestDetector(hold_ns=100 * MS, timeout_ns=3000 * MS)
    assert rest.began(slow_since_ns=200 * MS, now_ns=700 * MS) == 300 * MS
    assert rest.began(slow_since_ns=None, now_ns=3000 * MS) == 3000 * MS     # the timeout
    cb = _fake_cb()
    loop = PracticeLoop(cb, None, MovementConfig(rest_frames=1), 5, rest=rest)
    v_s = np.full(3, 0.5)
    loop.on_target(A @ v_s, 0)
    loop.on_motor_command(v_s, 0)          # settle_map: the map's command, at rest from 0
    loop.on_joint_states(np.zeros(3), np.zeros(3), 10 * MS)       # slow from here
    loop.on_hand(A @ v_s, 110 * MS)         # the frame at the hold's end
    loop.on_joint_states(np.zeros(3), np.zeros(3), 110 * MS)
    loop.tick(110 * MS)
    assert loop.phase == 'done' and loop.outcomes[-1].reached
    assert loop.outcomes[-1].iterations == 0
