"""Practice of reaching tasks (paper eq. 5-12): the one loop the node and every in-process
experiment and benchmark run.

`PracticeLoop` is pure and runs on a clock: observations are pushed in with `on_*` (V_s, the
target, hand and wrist r, joint states), `tick(now_ns)` returns the command to send. Phases of
one task (a target; a new one when the target moves by more than the task tolerance):
    settle_map  V_s sent: wait for rest, observe; psi there already -> done (v_c = 0)
    to_start    (restarting variants) move to the practice's start command, rest, observe
    moving      interpolate start -> goal; every fresh hand frame is a point q
    confirm     psi was 1 at q: hold in place, rest, check again (else the movement goes on)
    settle_end  end of the path: rest, check; the next iteration, or give up
    to_best     (variants that keep the best) given up: back to the best posture, observe
    done        hold the final command until the next task
At rest: every joint slower than `RestDetector.velocity` for its hold time (or the settle
timeout); the rest begins at the end of that hold, and psi at rest is checked on the mean of
`movement.rest_frames` hand frames taken from then on. A
success at rest (settle_map, confirm, settle_end) counts only when `movement.confirm_looks`
such views in a row give psi = 1: the first view below delta-hat among many is the luckiest
one, a second look on fresh frames is not. psi itself has the cerebellum's `stop_margin`.
Every event (task started, each iteration with its observed delta, the outcome) goes to
`report` as a `softarm_msgs.practice.PracticeEvent`; the node publishes them.

`SimulatedGraph` runs the loop in-process: it steps a simulated arm on its own clock and
feeds the loop what the node receives (joint states, camera frames at the camera rate, the
map's V_s answering each target frame), and applies the loop's commands to the arm.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from softarm_control.learning.cerebellum import Cerebellum, Practice
from softarm_control.learning.movement import Interpolation, MovementConfig
from softarm_control.learning.wrist_geometry import WristGeometry
from softarm_control.vision.observation import Observer
from softarm_core.arm_api import Arm
from softarm_core.settle import SettleWait
from softarm_msgs.practice import PracticeEvent

__all__ = ['GraphRates', 'PracticeLoop', 'PracticeOutcome', 'RestDetector', 'SimulatedGraph']

#: bound on simulated time per practice iteration in `SimulatedGraph.practise` (a guard: a
#: movement with its rests takes a few seconds)
_ITERATION_BOUND_NS = 60_000_000_000


@dataclass
class PracticeOutcome:
    """One task's practice. `iterations` counts practice movements (0: V_s itself was
    accurate enough; a replayed stored task that succeeds takes 1)."""

    reached: bool
    iterations: int
    replayed: bool                 # the task was in memory: its stored correction was used
    final_delta: float             # observed |target - hand| / extent at the end (fraction)
    deltas: list[float] = field(default_factory=list)  # observed after each movement
    command: np.ndarray | None = None   # (m,) held at the end
    initial_delta: float = float('inf')   # observed with the map's command V_s alone


@dataclass
class RestDetector:
    """At rest when every joint is slower than `velocity` (rad/s) for `hold_ns`, or after
    `timeout_ns` of waiting."""

    velocity: float = 0.02
    hold_ns: int = 100_000_000
    timeout_ns: int = 3_000_000_000

    def at_rest(self, since_ns: int, slow_since_ns: int | None, now_ns: int) -> bool:
        """since_ns: when waiting began; slow_since_ns: since when every joint is slow."""
        if now_ns - since_ns >= self.timeout_ns:
            return True
        return slow_since_ns is not None and now_ns - slow_since_ns >= self.hold_ns

    def began(self, slow_since_ns: int | None, now_ns: int) -> int:
        """When a rest found at `now_ns` began: the end of the hold after slow_since_ns (the
        arm was slow from then on, whenever the loop looked), else now (the timeout)."""
        if slow_since_ns is not None and now_ns - slow_since_ns >= self.hold_ns:
            return slow_since_ns + self.hold_ns
        return now_ns


#: a target frame farther than the task tolerance starts a new task only when this many come
#: in a row and their mean is beyond it too: a moved target stays moved, noisy frames do not
#: (with 0.5 px of noise and a 1.4 px tolerance, single frames beyond it come every few
#: seconds; a stereo target's triangulated depth has a noise of about half the tolerance,
#: 4.4 mm against 8.4 mm on the SoftArm, and three frames in a row beyond it came every few
#: seconds and threw the practice away: 1468 tasks begun for 10 targets; five such frames in a
#: row come about once in a million frames)
TARGET_MOVED_FRAMES = 5
#: the task's target is the mean of its latest frames within the tolerance (psi is judged
#: against it, not against the one noisy frame the task began with)
TARGET_MEAN_FRAMES = 20

_AT_REST = ('settle_map', 'to_start', 'confirm', 'settle_end', 'to_best')
_JUDGED = ('settle_map', 'confirm', 'settle_end')    # rests whose psi = 1 ends the task


class PracticeLoop:
    """V_s in, V_s + v_c out, practising each task to delta-hat (eq. 5-12); see the module."""

    def __init__(self, cb: Cerebellum, geometry: WristGeometry | None, movement: MovementConfig,
                 max_iterations: int, report: Callable[[PracticeEvent], None] | None = None,
                 rest: RestDetector | None = None,
                 hold: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.cb = cb
        self.geometry = geometry
        self.movement = movement
        self.max_iterations = max_iterations
        self.report = report
        self.rest = rest or RestDetector(timeout_ns=int(movement.settle_timeout_s * 1e9))
        self.hold = hold    # encoders -> command holding the posture (servo arms)
        self.v_s: np.ndarray | None = None
        self.target: np.ndarray | None = None
        self.hand: tuple[np.ndarray, int] | None = None     # (r, receive time ns)
        self.wrist: np.ndarray | None = None
        self.theta: np.ndarray | None = None
        self.session: Practice | None = None
        self.phase = 'idle'
        self.command: np.ndarray | None = None
        self.outcomes: list[PracticeOutcome] = []   # one per finished task
        self.tasks = 0                              # tasks begun (the events' task number)
        self._slow_since: int | None = None
        self._moved: list[np.ndarray] = []          # target frames beyond the tolerance
        self._target_frames: deque[np.ndarray] = deque(maxlen=TARGET_MEAN_FRAMES)
        self._path: Interpolation | None = None
        self._since = 0
        self._rested_ns: int | None = None          # when the current rest began
        self._frames: list[np.ndarray] = []         # hand frames at rest
        self._looks = 0                             # views at rest with psi = 1 so far
        self._checked_ns = -1
        self._stop_fraction = 1.0
        self._paused_at = 0
        self._deltas: list[float] = []
        self._initial_delta = float('inf')
        self._rest_begun = False                    # see take_rest_request

    # --- inputs ---------------------------------------------------------------------------

    def on_motor_command(self, v_s: np.ndarray, now_ns: int, answers: np.ndarray | None = None,
                         begin: bool = True) -> None:
        """V_s from the map. The first one after a new target starts that target's task (the
        map answers every target frame). `answers`: the target r this V_s answers, when the
        caller knows it (the map's stamped answer): one that answers another target than the
        current one (sent before the target moved, still in flight) starts nothing. With
        `begin` False, V_s is only held (the caller starts tasks from stamped answers)."""
        self.v_s = np.asarray(v_s, dtype=np.float64)
        if not begin or self.session is not None or self.target is None:
            return
        # twice the task tolerance: a single frame's noise is not another target (the task's
        # target is a mean of frames); an answer to the target before is far beyond it
        if answers is not None and \
                self.cb.delta(self.target, np.asarray(answers)) > 2 * self.cb.cfg.task_tolerance:
            return
        self._begin(now_ns)

    def on_target(self, r: np.ndarray, now_ns: int) -> None:
        """A target farther than the task tolerance from the current one in
        `TARGET_MOVED_FRAMES` frames in a row, and by their mean, is a new task, started by
        the next V_s; a frame within it refines the task's target (the mean of the latest
        `TARGET_MEAN_FRAMES`)."""
        r = np.asarray(r, dtype=np.float64)
        tolerance = self.cb.cfg.task_tolerance
        if self.target is not None:
            if self.cb.delta(self.target, r) <= tolerance:
                self._moved.clear()
                self._target_frames.append(r)
                self._set_target(np.mean(self._target_frames, axis=0))
                return
            self._moved.append(r)
            if len(self._moved) < TARGET_MOVED_FRAMES:
                return
            moved = np.mean(self._moved, axis=0)
            self._moved.clear()
            if self.cb.delta(self.target, moved) <= tolerance:
                return          # noise: the frames scatter about the target, not away from it
            r = moved
        self._moved.clear()
        self._target_frames.clear()
        self._target_frames.append(r)
        self.target = r
        self.session = None
        self.phase = 'idle'

    def _set_target(self, r: np.ndarray) -> None:
        """The current task's target, refined (the practice judges psi against it)."""
        self.target = r
        if self.session is not None:
            self.session.retarget(r)

    def on_hand(self, r: np.ndarray, stamp_ns: int) -> None:
        """The hand seen in a frame taken at `stamp_ns` (the image stamp, on the loop's clock)."""
        self.hand = (np.asarray(r, dtype=np.float64), stamp_ns)

    def on_wrist(self, r: np.ndarray) -> None:
        self.wrist = np.asarray(r, dtype=np.float64)

    def on_joint_states(self, position: np.ndarray, velocity: np.ndarray, now_ns: int) -> None:
        """position, velocity: (J,) encoders, rad and rad/s."""
        self.theta = np.asarray(position, dtype=np.float64)
        slow = bool(np.all(np.abs(velocity) < self.rest.velocity))
        if not slow:
            self._slow_since = None
        elif self._slow_since is None:
            self._slow_since = now_ns

    def reset(self) -> None:
        """Forget the current task (disabled, babbling): the next target starts a new one."""
        self.session, self.phase, self.target, self.command = None, 'idle', None, None
        self._rest_begun = False

    def restart(self, target: np.ndarray | None, v_s: np.ndarray | None, now_ns: int) -> None:
        """Forget the current task and begin one now on `target` (r) from `v_s`, the map's
        answer to it, when both are given (the corrector switched on after the map answered
        the target: the arm at V_s may hide the target from a camera, and then no frame
        would bring another V_s); else as `reset`."""
        self.reset()
        if target is None or v_s is None:
            return
        self.target = np.asarray(target, dtype=np.float64)
        self._moved.clear()
        self._target_frames.clear()
        self._target_frames.append(self.target)
        self.on_motor_command(v_s, now_ns)

    # --- the clock ------------------------------------------------------------------------

    def tick(self, now_ns: int) -> np.ndarray | None:
        """The (m,) command to send now (None: nothing to send yet)."""
        if self.session is None:
            return self.v_s
        if self.phase == 'moving':
            self._move(now_ns)
        elif self.phase in _AT_REST:
            ready, hand = self._view_at_rest(now_ns)
            if ready and not self._look_again(now_ns, hand):
                getattr(self, f'_after_{self.phase}')(now_ns, hand)
        return self.command

    def _begin(self, now_ns: int) -> None:
        assert self.v_s is not None and self.target is not None
        self.session = self.cb.begin(self.target, self.v_s)
        self.tasks += 1
        self._deltas, self._initial_delta = [], float('inf')
        self._enter('settle_map', now_ns, self.v_s.copy())
        self._report('started', now_ns, float('inf'), False)

    def _enter(self, phase: str, now_ns: int, command: np.ndarray | None = None) -> None:
        self.phase = phase
        self._since = now_ns
        self._slow_since = None   # rest is measured from here
        self._rested_ns, self._frames, self._looks = None, [], 0
        self._rest_begun = self._rest_begun or phase in _AT_REST
        if command is not None:
            self.command = command

    def take_rest_request(self) -> bool:
        """True once after the loop entered a rest: no frame of the arm settling after the
        next command is used (a view at rest takes only frames stamped after the rest), so
        the node asks the simulator to skip them (`camera/skip_settle`) before it sends that
        command, and `SimulatedGraph` skips them in-process."""
        begun, self._rest_begun = self._rest_begun, False
        return begun

    def _fresh_hand(self, after_ns: int) -> np.ndarray | None:
        """The newest hand frame taken at or after `after_ns` and not used yet."""
        if self.hand is None or self.hand[1] < after_ns or self.hand[1] <= self._checked_ns:
            return None
        self._checked_ns = self.hand[1]
        return self.hand[0]

    def _view_at_rest(self, now_ns: int) -> tuple[bool, np.ndarray | None]:
        """(ready, hand r): once at rest, the mean of `rest_frames` hand frames taken after
        the rest began (frame noise averages out); ready with fewer frames after the settle
        timeout, None if none came (the hand is out of view)."""
        if self._rested_ns is None:
            if not self.rest.at_rest(self._since, self._slow_since, now_ns):
                return False, None
            self._rested_ns = self.rest.began(self._slow_since, now_ns)
        hand = self._fresh_hand(self._rested_ns)
        if hand is not None:
            self._frames.append(hand)
        if len(self._frames) >= self.movement.rest_frames or \
                now_ns - self._rested_ns >= self.rest.timeout_ns:
            return True, np.mean(self._frames, axis=0) if self._frames else None
        return False, None

    def _look_again(self, now_ns: int, hand: np.ndarray | None) -> bool:
        """After a view at rest with psi = 1 that would end the task: True (and a new view
        begins, on frames taken from now) until `confirm_looks` views in a row said so."""
        s = self.session
        assert s is not None
        if self.phase not in _JUDGED or hand is None or not s.check(hand) or \
                (self.phase == 'settle_map' and s.stored is not None):
            return False
        self._looks += 1
        if self._looks >= self.movement.confirm_looks:
            return False
        self._rested_ns, self._frames = now_ns, []
        return True

    def _delta(self, hand: np.ndarray | None) -> float:
        assert self.target is not None
        return float('inf') if hand is None else float(self.cb.delta(self.target, hand))

    def _after_settle_map(self, now_ns: int, hand: np.ndarray | None) -> None:
        s = self.session
        assert s is not None
        delta = self._initial_delta = self._delta(hand)
        if hand is not None and s.check(hand) and s.stored is None:
            # the map's own movement met delta-hat: nothing to correct (v_c = 0 stored)
            s.next_goal(0.0, delta)
            s.finish(True, 0.0, s.v_s, delta)
            self._done(True, delta, now_ns)
        else:
            self._start_iteration(now_ns, hand)

    def _after_to_start(self, now_ns: int, hand: np.ndarray | None) -> None:
        self._start_movement(now_ns, hand)

    def _after_confirm(self, now_ns: int, hand: np.ndarray | None) -> None:
        s = self.session
        assert s is not None and self._path is not None
        if hand is None or not s.check(hand):
            # not confirmed at rest: the movement goes on from where it was held
            self._path.t0_ns += now_ns - self._paused_at
            self._enter('moving', now_ns)
            return
        self._end_iteration(now_ns, hand, True)

    def _after_settle_end(self, now_ns: int, hand: np.ndarray | None) -> None:
        s = self.session
        assert s is not None
        self._end_iteration(now_ns, hand, hand is not None and s.check(hand))

    def _after_to_best(self, now_ns: int, hand: np.ndarray | None) -> None:
        self._done(False, self._delta(hand), now_ns)

    def _move(self, now_ns: int) -> None:
        s = self.session
        assert s is not None and self._path is not None
        self.command = self._path.at(now_ns)
        hand = self._fresh_hand(self._since)      # a point q
        if hand is not None and s.check(hand):
            self._stop_fraction = self._path.fraction(now_ns)
            self._paused_at = now_ns
            if self.hold is not None and self.theta is not None:
                self.command = self.hold(self.theta)   # stop in place
            self._enter('confirm', now_ns)
        elif self._path.done(now_ns):
            self._stop_fraction = 1.0
            self._enter('settle_end', now_ns)

    def _end_iteration(self, now_ns: int, hand: np.ndarray | None, ok: bool) -> None:
        s = self.session
        assert s is not None and self.command is not None
        delta = self._delta(hand)
        s.finish(ok, self._stop_fraction, self.command, delta, hand)
        self._deltas.append(delta)
        self._report('iteration', now_ns, delta, ok)
        if ok:
            self._done(True, delta, now_ns)
        elif s.iterations < self.max_iterations:
            self._start_iteration(now_ns, hand)
        elif self.cb.variant.keeps_best and s.best_delta < delta:
            # this reading keeps what worked: end on the best posture found
            self._enter('to_best', now_ns, s.best_command.copy())
        else:
            self._done(False, delta, now_ns)

    def _start_iteration(self, now_ns: int, hand: np.ndarray | None) -> None:
        """hand: the view at rest where the arm is now."""
        s = self.session
        assert s is not None
        start = s.start_command()
        if self.command is not None and np.array_equal(start, self.command):
            self._start_movement(now_ns, hand)
        else:
            self._enter('to_start', now_ns, start.copy())

    def _start_movement(self, now_ns: int, hand: np.ndarray | None) -> None:
        """hand: the view at rest at the movement's start (gamma and delta there)."""
        s = self.session
        assert s is not None and self.target is not None
        delta, gamma = self._delta(hand), 0.0
        if hand is not None and self.wrist is not None and self.theta is not None \
                and self.geometry is not None:
            gamma = self.geometry.gamma(self.target, self.wrist, hand, self.theta)
        move = s.next_goal(gamma, delta, hand)
        self._path = Interpolation(move.start, move.goal, now_ns,
                                   int(self.movement.duration_s * 1e9))
        self._enter('moving', now_ns, move.start.copy())

    def _done(self, reached: bool, delta: float, now_ns: int) -> None:
        s = self.session
        assert s is not None and self.command is not None
        # iterations = practice movements (the map alone meeting delta-hat took none)
        self.outcomes.append(PracticeOutcome(reached, len(self._deltas), s.stored is not None,
                                             delta,
                                             list(self._deltas), self.command.copy(),
                                             self._initial_delta))
        self._report('outcome', now_ns, delta, reached)
        self._enter('done', now_ns)

    def _report(self, kind: str, now_ns: int, delta: float, reached: bool) -> None:
        s = self.session
        assert s is not None
        if self.report is not None:
            self.report(PracticeEvent(kind, self.tasks, len(self._deltas), float(delta),
                                      float(self.cb.cfg.delta_hat), bool(reached),
                                      s.stored is not None, max(0, int(now_ns))))


@dataclass
class GraphRates:
    """What the corrector node receives per simulated second: config/<arm>.yaml's
    `softarm_sim` joint_state_rate_hz and camera_rate_hz, the corrector's control_rate_hz;
    `skip_settle`: the corrector's skip_settle_frames (no frames while the arm settles into
    a rest, `camera/skip_settle`)."""

    joint_state_hz: float = 250.0
    camera_hz: float = 10.0
    control_hz: float = 100.0
    skip_settle: bool = True

    def validate(self) -> None:
        for key in ('joint_state_hz', 'camera_hz', 'control_hz'):
            if not getattr(self, key) > 0:
                raise ValueError(f'{key}: {getattr(self, key)} must be > 0')


class SimulatedGraph:
    """The corrector node's inputs and outputs in-process, on the simulated arm's clock.

    At `joint_state_hz` the loop gets the encoders and speeds (`on_joint_states`); at
    `camera_hz` a camera frame: the target's, hand's and wrist's r through `observer`, each
    one visible (a marker out of view sends nothing, as the detector does), and the map's
    answer V_s = reach(r_target) to every target frame; at `control_hz` the loop's tick,
    whose command goes to the arm (`apply_motor`: joint goals, or the softarm's muscle
    shares at its stiffness, as `pressure_command` carries them). With `skip_settle`, a rest
    the loop begins skips the frames as the simulator does (`softarm_sim.sim_runner`): none
    from its command until the arm is at rest (`softarm_core.settle.SettleWait` on the arm's
    `is_still`, checked at every joint state), then a frame of that state and the camera
    rate again; the arm is then a simulated one (`softarm_sim.arms.MujocoArm`: its
    `is_still` and its config's settle hold and timeout)."""

    def __init__(self, arm: Arm, observer: Observer, reach: Callable[[np.ndarray], np.ndarray],
                 rates: GraphRates) -> None:
        rates.validate()
        self.arm, self.observer, self.reach, self.rates = arm, observer, reach, rates
        self._periods = [int(round(1e9 / hz)) for hz in
                         (rates.joint_state_hz, rates.camera_hz, rates.control_hz)]

    def practise(self, loop: PracticeLoop) -> PracticeOutcome:
        """One task, the target where the arm's target is now, as the experiment node runs
        it: the map answers a frame of the target while the stage is off, then the loop
        restarts on that view and answer (the corrector switched on); it runs until it
        reports the task's outcome; the arm is left where the practice ended."""
        arm, settle_skipped = self.arm, self.rates.skip_settle
        t = arm.time_ns
        seen = self.observer.observe(arm, 'target')
        loop.restart(seen, None if seen is None else self.reach(seen), t)
        before = len(loop.outcomes)
        bound_ns = (loop.max_iterations + 2) * _ITERATION_BOUND_NS
        deadline = t + bound_ns
        due = [t, t, t]                 # joint_states, camera frame, tick
        step_ns = int(getattr(arm, 'timestep_ns', 0) or 1_000_000)
        settle: SettleWait | None = None  # frames skipped until the arm is at rest
        # the simulator's criterion: the arm model's settle hold and timeout
        hold_ns = int(arm.config.settle_hold_s * 1e9) if settle_skipped else 0
        timeout_ns = int(arm.config.settle_timeout_s * 1e9) if settle_skipped else 0
        while len(loop.outcomes) == before:
            if t > deadline:
                raise RuntimeError(f'no practice outcome after {bound_ns / 1e9:.0f} s of '
                                   f'simulated time (phase {loop.phase}, {loop.tasks} tasks '
                                   'begun: does the target observation jump by more than '
                                   'the task tolerance?)')
            if t >= due[0]:
                loop.on_joint_states(arm.joint_angles(), arm.joint_velocities(), t)
                due[0] += self._periods[0]
                if settle is not None and \
                        settle.ready(t, arm.is_still(), hold_ns, timeout_ns) is not False:
                    settle, due[1] = None, t        # at rest: its frame, then the rate
            if t >= due[1]:
                if settle is None:
                    self._frame(loop, t)
                due[1] += self._periods[1]
            if t >= due[2]:
                command = loop.tick(t)
                if loop.take_rest_request() and settle_skipped:
                    settle = SettleWait(requested_ns=t, require_motion=False)
                if command is not None:
                    arm.apply_motor(command)
                    if settle is not None:
                        settle.commanded(t)
                due[2] += self._periods[2]
            arm.step(max(1, int(round((min(due) - t) / step_ns))))
            t = arm.time_ns
        return loop.outcomes[-1]

    def _frame(self, loop: PracticeLoop, t: int) -> None:
        seen = {obj: self.observer.observe(self.arm, obj) for obj in ('target', 'hand', 'wrist')}
        if seen['target'] is not None:
            loop.on_target(seen['target'], t)
            loop.on_motor_command(self.reach(seen['target']), t, answers=seen['target'])
        if seen['hand'] is not None:
            loop.on_hand(seen['hand'], t)
        if seen['wrist'] is not None:
            loop.on_wrist(seen['wrist'])
