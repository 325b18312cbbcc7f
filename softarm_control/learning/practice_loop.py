"""The practice loop on a clock, for the node: the same steps as `practice.practice_task`, but
driven by messages (V_s, marker pixels, joint states) and a timer instead of the Arm API.

Pure: `CorrectorLoop.tick(now_ns)` returns the command to send; observations are pushed in
with `on_*`. Phases of one task (a target; a new one when the target moves by more than the
task tolerance):
    settle_map  V_s sent, wait for the arm to rest; psi there already -> done (v_c = 0)
    to_start    (restarting variants, signed_best) move to the practice's start command
    moving      interpolate start -> goal; every fresh hand frame is a point q
    confirm     psi was 1: hold the command, wait for rest, check again (else resume)
    settle_end  end of the path: wait for rest, check; next iteration or give up
    done        hold the final command until the next task
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from softarm_control.learning.cerebellum import Cerebellum, Practice
from softarm_control.learning.movement import Interpolation, MovementConfig
from softarm_control.learning.wrist_geometry import WristGeometry


@dataclass
class RestDetector:
    """At rest when every joint is slower than `velocity` for `hold_ns` (or after timeout)."""

    velocity: float = 0.02
    hold_ns: int = 100_000_000
    timeout_ns: int = 3_000_000_000

    def at_rest(self, since_ns: int, slow_since_ns: int | None, now_ns: int) -> bool:
        """since_ns: when waiting began; slow_since_ns: since when every joint is slow."""
        if now_ns - since_ns >= self.timeout_ns:
            return True
        return slow_since_ns is not None and now_ns - slow_since_ns >= self.hold_ns


class CorrectorLoop:
    """V_s in, V_s + v_c out, practising each task to delta-hat (eq. 5-12)."""

    def __init__(self, cb: Cerebellum, geometry: WristGeometry | None, movement: MovementConfig,
                 max_iterations: int, log: Callable[[str], None],
                 rest: RestDetector | None = None,
                 hold: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        self.cb = cb
        self.geometry = geometry
        self.movement = movement
        self.max_iterations = max_iterations
        self.log = log
        self.rest = rest or RestDetector(timeout_ns=int(movement.settle_timeout_s * 1e9))
        self.hold = hold    # encoders -> command holding the posture (servo arms), see movement
        self.v_s: np.ndarray | None = None
        self.target: np.ndarray | None = None
        self.hand: tuple[np.ndarray, int] | None = None     # (r, receive time ns)
        self.wrist: np.ndarray | None = None
        self.theta: np.ndarray | None = None
        self._slow_since: int | None = None
        self.session: Practice | None = None
        self.phase = 'idle'
        self.command: np.ndarray | None = None
        self._path: Interpolation | None = None
        self._since = 0
        self._checked_ns = -1
        self._stop_fraction = 1.0
        self._paused_at = 0
        self.outcomes: list[tuple[bool, int]] = []   # (reached, iterations) per finished task

    # --- inputs ---------------------------------------------------------------------------

    def on_motor_command(self, v_s: np.ndarray, now_ns: int) -> None:
        """V_s from the map. The first one after a new target starts that target's task (the
        map answers every target frame, so it is the answer to the new target)."""
        self.v_s = np.asarray(v_s, dtype=np.float64)
        if self.session is None and self.target is not None:
            self._begin(now_ns)

    def on_target(self, r: np.ndarray, now_ns: int) -> None:
        """A target farther than the task tolerance from the current one is a new task,
        started by the next V_s."""
        r = np.asarray(r, dtype=np.float64)
        same = self.target is not None and \
            self.cb.delta(self.target, r) <= self.cb.cfg.task_tolerance
        if same:
            return
        self.target = r
        self.session = None
        self.phase = 'idle'

    def on_hand(self, r: np.ndarray, now_ns: int) -> None:
        self.hand = (np.asarray(r, dtype=np.float64), now_ns)

    def on_wrist(self, r: np.ndarray) -> None:
        self.wrist = np.asarray(r, dtype=np.float64)

    def on_joint_states(self, position: np.ndarray, velocity: np.ndarray, now_ns: int) -> None:
        self.theta = position
        slow = bool(np.all(np.abs(velocity) < self.rest.velocity))
        if not slow:
            self._slow_since = None
        elif self._slow_since is None:
            self._slow_since = now_ns

    def reset(self) -> None:
        """Forget the current task (e.g. when disabled)."""
        self.session, self.phase, self.target, self.command = None, 'idle', None, None

    # --- the clock ------------------------------------------------------------------------

    def _begin(self, now_ns: int) -> None:
        assert self.v_s is not None and self.target is not None
        self.session = self.cb.begin(self.target, self.v_s)
        replay = ' (stored task: replay)' if self.session.stored is not None else ''
        self.log(f'new task{replay}: practising to delta-hat {self.cb.cfg.delta_hat:.2%}')
        self._enter('settle_map', now_ns, self.v_s)

    def _enter(self, phase: str, now_ns: int, command: np.ndarray | None = None) -> None:
        self.phase = phase
        self._since = now_ns
        self._slow_since = None   # rest is measured from here
        if command is not None:
            self.command = command

    def _rested(self, now_ns: int) -> bool:
        return self.rest.at_rest(self._since, self._slow_since, now_ns)

    def _fresh_hand(self, now_ns: int) -> np.ndarray | None:
        """The newest hand frame received after the phase began, once."""
        if self.hand is None or self.hand[1] <= max(self._since, self._checked_ns):
            return None
        self._checked_ns = self.hand[1]
        return self.hand[0]

    def tick(self, now_ns: int) -> np.ndarray | None:
        """The command to send now (None: nothing to send yet)."""
        s = self.session
        if s is None:
            return self.v_s
        if self.phase == 'settle_map' and self._rested(now_ns):
            hand = self._fresh_hand(now_ns)
            if hand is None:
                return self.command
            delta = self.cb.delta(self.target, hand)
            if delta <= self.cb.cfg.delta_hat and s.stored is None:
                s.next_goal(0.0, delta)
                s.finish(True, 0.0, self.v_s, delta)
                self._done(True, f'the map alone is within delta-hat ({delta:.2%})', now_ns)
            else:
                self._start_iteration(now_ns)
        elif self.phase == 'to_start' and self._rested(now_ns):
            self._start_movement(now_ns)
        elif self.phase == 'moving':
            assert self._path is not None
            self.command = self._path.at(now_ns)
            hand = self._fresh_hand(now_ns)
            if hand is not None and s.check(hand):
                self._stop_fraction = self._path.fraction(now_ns)
                self._paused_at = now_ns
                if self.hold is not None and self.theta is not None:
                    self.command = self.hold(self.theta)   # stop in place
                self._enter('confirm', now_ns)
            elif self._path.done(now_ns):
                self._stop_fraction = 1.0
                self._enter('settle_end', now_ns)
        elif self.phase in ('confirm', 'settle_end') and self._rested(now_ns):
            hand = self._fresh_hand(now_ns)
            if hand is None:
                return self.command
            ok = s.check(hand)
            delta = self.cb.delta(self.target, hand)
            if self.phase == 'confirm' and not ok:
                # not confirmed at rest: the movement goes on from where it was held
                assert self._path is not None
                self._path.t0_ns += now_ns - self._paused_at
                self._enter('moving', now_ns)
                return self.command
            s.finish(ok, self._stop_fraction, self.command, delta)
            self.log(f'practice iteration {s.iterations}: delta {delta:.2%}'
                     f'{" <= delta-hat" if ok else ""}')
            if ok:
                self._done(True, f'reached after {s.iterations} iteration(s), stored', now_ns)
            elif s.iterations >= self.max_iterations:
                self._done(False, f'not reached in {s.iterations} iterations '
                                  f'(best delta {s.best_delta:.2%})', now_ns)
            else:
                self._start_iteration(now_ns)
        return self.command

    def _start_iteration(self, now_ns: int) -> None:
        s = self.session
        assert s is not None
        start = s.start_command()
        if self.command is not None and np.array_equal(start, self.command):
            self._start_movement(now_ns)
        else:
            self._enter('to_start', now_ns, start.copy())

    def _start_movement(self, now_ns: int) -> None:
        s = self.session
        assert s is not None and self.target is not None
        hand = self.hand[0] if self.hand is not None else None
        if hand is None or self.wrist is None or self.theta is None or self.geometry is None:
            gamma, delta = 0.0, np.inf
        else:
            gamma = self.geometry.gamma(self.target, self.wrist, hand, self.theta)
            delta = self.cb.delta(self.target, hand)
        move = s.next_goal(gamma, delta)
        self._path = Interpolation(move.start, move.goal, now_ns,
                                   int(self.movement.duration_s * 1e9))
        self._enter('moving', now_ns, move.start.copy())

    def _done(self, reached: bool, text: str, now_ns: int) -> None:
        s = self.session
        assert s is not None
        self.outcomes.append((reached, s.iterations))
        self.log(f'task {"reached" if reached else "failed"}: {text}')
        if not reached and self.cb.variant.keeps_best:
            self.command = s.best_command.copy()
        self._enter('done', now_ns)
