"""The node's practice loop on a fake clock, with a fake arm that rests where it is commanded
and a camera that sees r_hand = A u: it practises to delta-hat, stores, and replays."""

import numpy as np

from softarm_control.learning.cerebellum import Cerebellum, CerebellumConfig
from softarm_control.learning.movement import MovementConfig
from softarm_control.learning.practice_loop import CorrectorLoop, RestDetector

A = np.array([[0.6, 0.3, 0.1], [-0.2, 0.5, 0.3]])
MS = 1_000_000


def _run(loop: CorrectorLoop, r_target: np.ndarray, v_s: np.ndarray, t0: int,
         max_ms: int = 200_000) -> tuple[int, np.ndarray]:
    command = v_s
    loop.on_target(r_target, t0)
    loop.on_motor_command(v_s, t0)
    for t in range(t0, t0 + max_ms * MS, 10 * MS):
        loop.on_joint_states(np.zeros(3), np.zeros(3), t)     # the fake arm is always at rest
        loop.on_hand(A @ command, t)
        loop.on_wrist(np.zeros(2))
        out = loop.tick(t)
        if out is not None:
            command = out
        if loop.phase == 'done':
            return t, command
    raise AssertionError(f'no outcome; phase {loop.phase}')


def test_loop_practises_stores_and_replays():
    cb = Cerebellum(CerebellumConfig(variant='bipolar_best', kappa=[0.05], delta_hat=0.01,
                                     seed=3), 3, extent=1.0)
    logs: list[str] = []
    loop = CorrectorLoop(cb, None, MovementConfig(duration_s=0.1), 200, logs.append,
                         RestDetector(hold_ns=20 * MS))
    v_s = np.full(3, 0.5)
    u_star = v_s + np.array([0.04, -0.03, 0.02])
    r_target = A @ u_star
    t, command = _run(loop, r_target, v_s, 0)
    assert loop.outcomes[-1][0], logs[-3:]
    assert np.linalg.norm(A @ command - r_target) <= 0.01
    assert any('practice iteration' in m for m in logs)
    assert len(cb.memory) == 1
    # another target, then the first again: a stored task, one iteration
    _run(loop, A @ (v_s + 0.05), v_s, t + MS)
    t2, command2 = _run(loop, r_target, v_s, t + 400_000 * MS)
    assert loop.outcomes[-1] == (True, 1)
    np.testing.assert_allclose(command2, command)
