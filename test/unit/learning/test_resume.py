"""Resuming babbling: N steps in one go equal N/2 + save + load + N/2, bit for bit, through
the classes the sofm_controller node runs (SensoryMotorMap, BabbleSession); older map files
(version 1, no resume state) still load."""

from __future__ import annotations

import json

import numpy as np
import pytest

from softarm_control.learning.babbling import BabbleSession
from softarm_control.learning.cerebellum import Cerebellum, CerebellumConfig
from softarm_control.learning.sofm import MapConfig, MapDims, MapFileError, SensoryMotorMap
from softarm_control.learning.task_memory import attach_to_map_file, load_memory

DIMS = MapDims('planar', n_visual=2, n_joints=3, n_motors=3)
N = 240


def observe(u: np.ndarray) -> tuple[np.ndarray | None, np.ndarray, bool]:
    """A deterministic toy arm: (r (2,) or None when 'unseen', theta (3,), settle timed out)."""
    theta = 2.0 * u - 1.0
    r = np.array([0.5 + 0.3 * np.cos(theta[0]) * u[1], 0.5 + 0.3 * np.sin(theta[2]) * u[0]])
    return (None if u[1] > 0.9 else r), theta, bool(u[2] < 0.05)


def babble(smap: SensoryMotorMap, session: BabbleSession, steps: int) -> None:
    """What the node does per step: draw, move, learn if seen, count."""
    for _ in range(steps):
        u = session.next_command(smap.dims.n_motors)
        r, theta, timed_out = observe(u)
        if r is not None:
            smap.train_step(r, theta, u)
        session.finish_step(updated=r is not None, timed_out=timed_out)


def fresh(llm: bool) -> SensoryMotorMap:
    return SensoryMotorMap(MapConfig(lattice=[6, 5], steps=N, llm=llm, seed=4), DIMS)


@pytest.mark.parametrize('llm', [False, True])
def test_interrupted_and_resumed_babbling_equals_an_uninterrupted_run(tmp_path, llm):
    whole, whole_session = fresh(llm), BabbleSession(seed=7)
    babble(whole, whole_session, N)

    first, session = fresh(llm), BabbleSession(seed=7)
    babble(first, session, N // 2)
    path = session.attach(first).save(tmp_path / 'map.npz')
    del first, session                                      # the process died here
    resumed = SensoryMotorMap.load(path, arm='planar', dims=DIMS)
    # the seed given at restart is that of the parameters; the saved stream wins
    resumed_session = BabbleSession.from_map(resumed, seed=99)
    assert resumed.t == resumed_session.counts.updates > 0
    babble(resumed, resumed_session, N - N // 2)

    assert resumed.t == whole.t
    assert resumed_session.counts == whole_session.counts
    assert 0 < whole_session.counts.unseen < N and whole_session.counts.unsettled > 0
    np.testing.assert_array_equal(resumed.weights, whole.weights)
    np.testing.assert_array_equal(resumed.motors, whole.motors)
    if llm:
        np.testing.assert_array_equal(resumed.jacobians, whole.jacobians)
    np.testing.assert_array_equal(resumed_session.next_command(3), whole_session.next_command(3))


def babble_ahead(smap: SensoryMotorMap, session: BabbleSession, steps: int,
                 path) -> None:
    """The node babbling ahead: command k + 1 is drawn before step k finishes, and the map
    is saved (autosave) after each step finishes, while k + 1 is in flight."""
    pending = [session.next_command(smap.dims.n_motors)]
    for _ in range(steps):
        pending.append(session.next_command(smap.dims.n_motors))   # k + 1 goes out
        u = pending.pop(0)
        r, theta, timed_out = observe(u)                            # step k is seen
        if r is not None:
            smap.train_step(r, theta, u)
        session.finish_step(updated=r is not None, timed_out=timed_out)
        session.attach(smap).save(path)


def test_babbling_ahead_saves_the_stream_from_the_first_unfinished_command(tmp_path):
    """A crash while command k + 1 is in flight: the resumed session draws k + 1 again, so
    the commands and the map equal those of an uninterrupted run without babbling ahead."""
    whole, whole_session = fresh(True), BabbleSession(seed=7)
    babble(whole, whole_session, N)

    first, session = fresh(True), BabbleSession(seed=7)
    path = tmp_path / 'map.npz'
    babble_ahead(first, session, N // 2, path)
    del first, session                  # died with a command drawn and not finished
    resumed = SensoryMotorMap.load(path, arm='planar', dims=DIMS)
    resumed_session = BabbleSession.from_map(resumed, seed=99)
    babble_ahead(resumed, resumed_session, N - N // 2, path)
    np.testing.assert_array_equal(resumed.weights, whole.weights)
    assert resumed_session.counts == whole_session.counts
    # commands abandoned (babbling switched off) stay drawn: the stream goes on after them
    session = BabbleSession(seed=7)
    drawn = [session.next_command(3) for _ in range(2)]
    session.abandon()
    again = BabbleSession.from_state(session.state()).next_command(3)
    reference = BabbleSession(seed=7)
    expected = [reference.next_command(3) for _ in range(3)]
    np.testing.assert_array_equal(drawn, expected[:2])
    np.testing.assert_array_equal(again, expected[2])


def test_a_map_without_resume_state_starts_a_fresh_session(tmp_path):
    smap = fresh(False)
    babble(smap, BabbleSession(seed=1), 10)
    path = smap.save(tmp_path / 'map.npz')          # saved without attaching a session
    session = BabbleSession.from_map(SensoryMotorMap.load(path), seed=3)
    assert session.counts.steps == 0
    np.testing.assert_array_equal(session.next_command(3), BabbleSession(3).next_command(3))


def _rewrite_meta(path, edit) -> None:
    with np.load(path, allow_pickle=False) as npz:
        data = {k: npz[k] for k in npz.files}
    meta = json.loads(str(data['meta']))
    edit(meta)
    data['meta'] = np.array(json.dumps(meta))
    np.savez(path, **data)


def test_version_1_map_files_still_load(tmp_path):
    smap, session = fresh(False), BabbleSession(seed=1)
    babble(smap, session, 30)
    path = session.attach(smap).save(tmp_path / 'map.npz')

    def to_v1(meta):
        meta['version'] = 1
        del meta['resume']
    _rewrite_meta(path, to_v1)
    old = SensoryMotorMap.load(path, arm='planar')
    assert old.resume is None and old.t == smap.t
    np.testing.assert_array_equal(old.motors, smap.motors)


@pytest.mark.parametrize('bad, match', [
    ({'kind': 'other'}, 'not a babbling session'),
    ({'kind': 'babble_session', 'seed': 1}, 'bad babbling resume state'),
    ({'kind': 'babble_session', 'seed': 1, 'rng': {'bit_generator': 'PCG64', 'state': 3},
      'counts': {}}, 'bad babbling resume state'),
    ({'kind': 'babble_session', 'seed': 1, 'rng': BabbleSession(1).state()['rng'],
      'counts': {'steps': 1, 'bogus': 2}}, 'bad babbling resume state'),
])
def test_bad_resume_state_is_named(bad, match):
    with pytest.raises(ValueError, match=match):
        BabbleSession.from_state(bad)


def test_resume_state_of_the_wrong_type_is_a_map_file_error(tmp_path):
    path = fresh(False).save(tmp_path / 'map.npz')
    _rewrite_meta(path, lambda meta: meta.update(resume=[1, 2]))
    with pytest.raises(MapFileError, match='map.npz: bad resume state'):
        SensoryMotorMap.load(path)


def test_the_task_memory_keeps_the_resume_state(tmp_path):
    """The corrector attaches its task memory to the same file: the session survives it."""
    smap, session = fresh(False), BabbleSession(seed=1)
    babble(smap, session, 20)
    path = session.attach(smap).save(tmp_path / 'map.npz')
    attach_to_map_file(path, Cerebellum(CerebellumConfig(), 3, 0.5), 'planar')
    back = SensoryMotorMap.load(path, arm='planar')
    assert BabbleSession.from_map(back, seed=0).counts == session.counts
    assert load_memory(path, 'planar') is not None
