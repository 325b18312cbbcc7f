"""Practice on the simulated planar arm (small map, few targets): the error falls with practice,
a stored task is reached again on its first try, also after a save/load with the map."""

import numpy as np
import pytest

from softarm_control.experiment.cerebellar import RecordingObserver, observed_extent, pixel_scale
from softarm_control.learning.babbling import babble
from softarm_control.learning.cerebellum import Cerebellum, CerebellumConfig
from softarm_control.learning.movement import (
    Interpolation,
    MovementConfig,
    ServoPostureCommand,
    execute,
    move_to,
)
from softarm_control.learning.practice import practice_task
from softarm_control.learning.sofm import MapConfig, MapDims, SensoryMotorMap
from softarm_control.learning.task_memory import MemoryFileError, load_memory, save_with_map
from softarm_control.learning.wrist_geometry import WristGeometry
from softarm_control.vision.observation import ProjectedObserver
from softarm_sim.arms import make_arm, model_path, reachable_targets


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
    return arm, observer, smap, scale, extent, targets, geometry


def _cerebellum(planar, **kw) -> Cerebellum:
    arm, _, _, scale, extent, _, _ = planar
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
    arm, observer, *_ = planar
    start, goal = np.full(3, 0.3), np.full(3, 0.7)
    move_to(arm, goal)
    r_goal = observer.observe(arm, 'hand')
    move_to(arm, start)
    mid = start + 0.5 * (goal - start)
    move_to(arm, mid)
    r_mid = observer.observe(arm, 'hand')
    move_to(arm, start)
    hold = ServoPostureCommand.for_model(model_path('planar'), arm.joint_names)
    result = execute(arm, observer, start, goal,
                     lambda r: np.linalg.norm(r - r_mid) < 0.01, MovementConfig(), hold)
    assert result.reached and 0.3 < result.fraction < 0.8
    assert np.linalg.norm(observer.observe(arm, 'hand') - r_mid) < 0.01
    assert np.linalg.norm(observer.observe(arm, 'hand') - r_goal) > 0.05   # it did not go on


def test_practice_lowers_the_error_and_a_stored_task_replays_first_try(planar, tmp_path):
    arm, observer, smap, _, _, targets, geometry = planar
    cb = _cerebellum(planar)
    mcfg = MovementConfig()
    reached, befores, afters = [], [], []
    for target in targets:
        arm.place_target(target)
        r_t = observer.observe(arm, 'target')
        move_to(arm, smap.reach(r_t))
        before = np.linalg.norm(arm.marker_positions()['hand'] - target)
        out = practice_task(arm, observer, smap, cb, geometry, r_t, 100, mcfg)
        after = np.linalg.norm(arm.marker_positions()['hand'] - target)
        befores.append(before)
        afters.append(after)
        reached.append((r_t, out))
    # bipolar_best ends on its best posture: never worse; on average far better
    assert all(a <= b + 1e-3 for a, b in zip(afters, befores)), (befores, afters)
    assert np.mean(afters) < 0.5 * np.mean(befores), (befores, afters)
    stored = [(r, o) for r, o in reached if o.reached]
    assert len(stored) >= 2, [o.iterations for _, o in reached]
    assert len(cb.memory) == len(stored)
    for r_t, _ in stored:       # the same targets again: one movement each
        again = practice_task(arm, observer, smap, cb, geometry, r_t, 1, mcfg)
        assert again.replayed and again.reached and again.iterations == 1

    path = save_with_map(smap, cb, tmp_path / 'map.npz')
    assert SensoryMotorMap.load(path, arm='planar').n_neurons == smap.n_neurons
    loaded = load_memory(path, 'planar')
    assert loaded is not None and len(loaded.memory) == len(cb.memory)
    np.testing.assert_array_equal(loaded.cset.phi, cb.cset.phi)
    for r_t, _ in stored:
        again = practice_task(arm, observer, smap, loaded, geometry, r_t, 1, mcfg)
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
