"""The map: winner search, neighbourhood, schedules, eq. 4 convergence, persistence."""

from __future__ import annotations

import dataclasses
import json
import zipfile

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from softarm_control.learning.sofm import (
    MAP_VERSION,
    MapConfig,
    MapDims,
    MapFileError,
    Schedule,
    SensoryMotorMap,
)
from softarm_core.config import ConfigError, from_params

DIMS = MapDims('planar', n_visual=2, n_joints=3, n_motors=3)
lattices = st.lists(st.integers(1, 6), min_size=1, max_size=3)


def make_map(lattice=(4, 5), dims=DIMS, **kw) -> SensoryMotorMap:
    return SensoryMotorMap(MapConfig(lattice=list(lattice), **kw), dims)


# --- winner and neighbourhood ------------------------------------------------------------

@given(lattice=lattices, seed=st.integers(0, 2**31), data=st.data())
def test_winner_matches_brute_force(lattice, seed, data):
    smap = make_map(lattice, seed=seed)
    x = np.array(data.draw(st.lists(st.floats(-2, 2), min_size=5, max_size=5)))
    brute = min(range(smap.n_neurons),
                key=lambda j: sum((smap.weights[j, k] - x[k]) ** 2 for k in range(5)))
    d = np.linalg.norm(smap.weights - x, axis=1)
    assert smap.winner(x) == brute or np.isclose(d[smap.winner(x)], d[brute])


@given(seed=st.integers(0, 2**31), data=st.data())
def test_visual_winner_uses_visual_part_and_optional_posture(seed, data):
    smap = make_map((5, 5), seed=seed, theta_weight=0.5, reach_posture_weight=0.2)
    r = np.array(data.draw(st.lists(st.floats(0, 1), min_size=2, max_size=2)))
    theta = np.array(data.draw(st.lists(st.floats(-1, 1), min_size=3, max_size=3)))
    vis = ((smap.weights[:, :2] - r) ** 2).sum(1)
    post = ((smap.weights[:, 2:] - 0.5 * theta) ** 2).sum(1)
    assert np.isclose(vis[smap.visual_winner(r)], vis.min())
    both = vis + 0.2 * post
    assert np.isclose(both[smap.visual_winner(r, theta)], both.min())


@given(lattice=lattices, sigma=st.floats(0.2, 10), data=st.data())
def test_neighbourhood_is_the_gaussian_of_lattice_distance(lattice, sigma, data):
    smap = make_map(lattice)
    s = data.draw(st.integers(0, smap.n_neurons - 1))
    pos = smap.lattice_positions()
    expected = np.exp(-((pos - pos[s]) ** 2).sum(1) / (2 * sigma ** 2))
    h = smap.neighbourhood(s, sigma)
    assert h.shape == (smap.n_neurons,)
    np.testing.assert_allclose(h, expected, rtol=1e-12, atol=1e-300)
    assert h[s] == 1.0 and h.max() == 1.0


def test_lattice_positions_follow_the_flat_index():
    smap = make_map((2, 3, 4))
    pos = smap.lattice_positions()
    assert pos.shape == (24, 3)
    assert pos[0].tolist() == [0, 0, 0] and pos[-1].tolist() == [1, 2, 3]
    assert np.ravel_multi_index(pos.T, (2, 3, 4)).tolist() == list(range(24))


# --- schedules ---------------------------------------------------------------------------

@given(start=st.floats(1e-3, 10), end=st.floats(1e-3, 10), steps=st.integers(2, 5000))
def test_schedule_is_monotone_and_hits_its_endpoints(start, end, steps):
    sched = Schedule(start, end, steps)
    values = sched.at(np.arange(steps + 5))
    assert np.isclose(values[0], start) and np.isclose(values[steps - 1], end)
    assert np.allclose(values[steps - 1:], end)  # stays at the end value afterwards
    d = np.diff(values)
    assert (d <= 1e-12).all() if end <= start else (d >= -1e-12).all()
    assert np.isclose(sched.at(steps // 2), start * (end / start) ** ((steps // 2) / (steps - 1)))


def test_train_step_uses_the_scheduled_eps_and_sigma():
    smap = make_map((6,), steps=10, eps_start=0.5, eps_end=0.05, sigma_start=2.0, sigma_end=0.5)
    for _ in range(9):
        smap.train_step(np.array([0.5, 0.5]), np.zeros(3), np.full(3, 0.5))
    assert smap.t == 9
    before = smap.motors.copy()
    u = np.array([1.0, 0.0, 1.0])
    s = smap.train_step(np.array([0.5, 0.5]), np.zeros(3), u)
    h = smap.neighbourhood(s, 0.5)
    np.testing.assert_allclose(smap.motors, before + 0.05 * h[:, None] * (u - before))


@given(lattice=lattices, llm=st.booleans(), steps=st.integers(1, 30), seed=st.integers(0, 99))
def test_train_step_equals_the_full_kohonen_and_eq4_update(lattice, llm, steps, seed):
    """Reference: every neuron updated with the full h (no window), plain numpy."""
    rng = np.random.default_rng(seed)
    smap = make_map(lattice, llm=llm, steps=steps, sigma_start=3.0, sigma_end=0.2, seed=seed)
    w, v = smap.weights.copy(), smap.motors.copy()
    jac = None if smap.jacobians is None else smap.jacobians.copy()
    for t in range(steps):
        r, theta, u = rng.uniform(0, 1, 2), rng.uniform(-1, 1, 3), rng.uniform(0, 1, 3)
        x = np.concatenate([r, smap.config.theta_weight * theta])
        s_ref = int(np.argmin(((w - x) ** 2).sum(1)))
        s = smap.train_step(r, theta, u)
        assert s == s_ref
        h = smap.neighbourhood(s, smap.config.sigma.at(t))
        a = smap.config.eps.at(t) * h[:, None]
        if jac is not None:
            d = r - w[:, :2]
            res = u - v - np.einsum('jmr,jr->jm', jac, d)
            g = smap.config.eps_jacobian.at(t) * h / ((d * d).sum(1) + smap.config.jacobian_delta)
            jac = jac + g[:, None, None] * res[:, :, None] * d[:, None, :]
        w, v = w + a * (x - w), v + a * (u - v)
    np.testing.assert_allclose(smap.weights, w, rtol=0, atol=1e-12)
    np.testing.assert_allclose(smap.motors, v, rtol=0, atol=1e-12)
    if jac is not None:
        np.testing.assert_allclose(smap.jacobians, jac, rtol=0, atol=1e-9)


# --- eq. 4 and learning ------------------------------------------------------------------

def test_motor_vector_converges_to_mean_command_of_its_receptive_field():
    """With a fixed map and a narrow neighbourhood, V_j -> mean u over the inputs j wins."""
    rng = np.random.default_rng(3)
    smap = make_map((3, 3), steps=8000, eps_start=0.005, eps_end=0.005,
                    sigma_start=0.05, sigma_end=0.05, theta_weight=1.0)
    frozen = smap.weights.copy()
    commands, winners = [], []
    for _ in range(8000):
        r, theta = rng.uniform(0, 1, 2), rng.uniform(-0.5, 0.5, 3)
        u = rng.uniform(0, 1, 3)
        u[0] = 0.2 + 0.6 * r[0]     # a systematic relation the field means must show
        winners.append(smap.train_step(r, theta, u))
        commands.append(u)
        smap.weights = frozen       # only V learns here: receptive fields stay put
    winners, commands = np.array(winners), np.array(commands)
    field_means = []
    for j in np.unique(winners):
        mine = winners == j
        if mine.sum() < 300:
            continue
        # constant eps: V is an exponential moving average (std ~0.015 here) of its commands
        np.testing.assert_allclose(smap.motors[j], commands[mine].mean(0), atol=0.05)
        field_means.append(commands[mine].mean(0)[0])
    assert len(field_means) >= 4 and np.ptp(field_means) > 0.15  # fields really differ


def test_training_orders_the_map_and_reach_inverts_a_linear_plant():
    """u -> r linear: the trained map reaches targets; LLM interpolates it exactly."""
    rng = np.random.default_rng(0)
    plant = np.array([[0.6, 0.2, 0.0], [-0.1, 0.5, 0.3]])
    dims = MapDims('test', 2, 3, 3)
    targets = [plant @ rng.uniform(0.1, 0.9, 3) for _ in range(200)]

    def mean_error(smap: SensoryMotorMap) -> float:
        return float(np.mean([np.linalg.norm(plant @ smap.reach(r) - r) for r in targets]))

    maps = {llm: SensoryMotorMap(MapConfig(lattice=[8, 8], steps=2000, theta_weight=0.3,
                                           llm=llm, sigma_start=4.0, sigma_end=0.3), dims)
            for llm in (False, True)}
    untrained = mean_error(maps[False])
    for _ in range(2000):
        u = rng.uniform(0, 1, 3)
        for smap in maps.values():
            smap.train_step(plant @ u, u, u)
    basic, llm = mean_error(maps[False]), mean_error(maps[True])
    assert basic < 0.2 * untrained
    assert llm < 0.1 * basic


def test_correction_moves_toward_target_with_local_jacobian():
    smap = make_map((2, 2), llm=True)
    smap.jacobians[:] = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    u = np.array([0.5, 0.5, 0.5])
    out = smap.correct(u, np.array([0.6, 0.4]), np.array([0.5, 0.5]), np.zeros(3))
    np.testing.assert_allclose(out, [0.6, 0.4, 0.5])
    with pytest.raises(ValueError, match='llm'):
        make_map((2, 2)).correct(u, np.zeros(2), np.zeros(2), np.zeros(3))


def test_bad_inputs_are_named():
    smap = make_map()
    with pytest.raises(ValueError, match='theta'):
        smap.train_step(np.zeros(2), np.zeros(4), np.zeros(3))
    with pytest.raises(ValueError, match='r: contains NaN'):
        smap.train_step(np.array([np.nan, 0.0]), np.zeros(3), np.zeros(3))


def test_config_validation_names_the_key():
    with pytest.raises(ConfigError, match='map.lattice'):
        MapConfig(lattice=[2, 2, 2, 2]).validate()
    with pytest.raises(ConfigError, match='eps_end'):
        from_params(MapConfig, {'eps_end': 0.0})
    cfg = from_params(MapConfig, {'lattice': [3, 4], 'llm': True})
    assert cfg.n_neurons == 12 and cfg.llm


# --- persistence -------------------------------------------------------------------------

def trained(tmp_path, llm=True) -> tuple[SensoryMotorMap, object]:
    smap = make_map((3, 4), llm=llm, steps=50)
    rng = np.random.default_rng(1)
    for _ in range(50):
        smap.train_step(rng.uniform(0, 1, 2), rng.uniform(-1, 1, 3), rng.uniform(0, 1, 3))
    return smap, smap.save(tmp_path / 'maps' / 'm.npz')


@pytest.mark.parametrize('llm', [False, True])
def test_save_load_round_trip(tmp_path, llm):
    smap, path = trained(tmp_path, llm)
    back = SensoryMotorMap.load(path, arm='planar', dims=DIMS)
    assert back.config == smap.config and back.dims == smap.dims and back.t == smap.t
    np.testing.assert_array_equal(back.weights, smap.weights)
    np.testing.assert_array_equal(back.motors, smap.motors)
    if llm:
        np.testing.assert_array_equal(back.jacobians, smap.jacobians)
    else:
        assert back.jacobians is None
    r = np.array([0.3, 0.7])
    np.testing.assert_array_equal(back.reach(r), smap.reach(r))
    assert [p.name for p in path.parent.iterdir()] == ['m.npz']  # no temp file left


def test_load_missing_file(tmp_path):
    with pytest.raises(MapFileError, match='no such map file'):
        SensoryMotorMap.load(tmp_path / 'nope.npz')


@pytest.mark.parametrize('keep', [0.0, 0.3, 0.9])
def test_load_truncated_file(tmp_path, keep):
    _, path = trained(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * keep)])
    with pytest.raises(MapFileError, match=f'{path.name}.*truncated or not a map file'):
        SensoryMotorMap.load(path)


def _rewrite(path, **changes):
    with np.load(path, allow_pickle=False) as npz:
        data = {k: npz[k] for k in npz.files}
    meta = json.loads(str(data['meta']))
    for key, value in changes.items():
        if key in ('version', 'format'):
            meta[key] = value
        elif key == 'arm':
            meta['dims']['arm'] = value
        else:
            data[key] = value
    data['meta'] = np.array(json.dumps(meta))
    np.savez(path, **data)


def test_load_other_version(tmp_path):
    _, path = trained(tmp_path)
    _rewrite(path, version=MAP_VERSION + 1)
    with pytest.raises(MapFileError, match=f'm.npz: map file version {MAP_VERSION + 1}'):
        SensoryMotorMap.load(path)


def test_load_other_arm(tmp_path):
    _, path = trained(tmp_path)
    _rewrite(path, arm='softarm')
    with pytest.raises(MapFileError, match="m.npz: the map is for arm 'softarm', not 'planar'"):
        SensoryMotorMap.load(path, arm='planar')


def test_load_other_dims_and_bad_arrays(tmp_path):
    _, path = trained(tmp_path)
    with pytest.raises(MapFileError, match='dimensions'):
        SensoryMotorMap.load(path, dims=dataclasses.replace(DIMS, n_visual=4))
    _rewrite(path, motors=np.zeros((5, 3)))
    with pytest.raises(MapFileError, match="'motors' has shape"):
        SensoryMotorMap.load(path)


def test_load_other_format_and_pickled_objects(tmp_path):
    path = tmp_path / 'x.npz'
    np.savez(path, meta=np.array(json.dumps({'format': 'something else'})))
    with pytest.raises(MapFileError, match='not a softarm_control.learning.sofm map file'):
        SensoryMotorMap.load(path)
    np.savez(path, meta=np.array([{'a': 1}], dtype=object))
    with pytest.raises(MapFileError, match='x.npz'):
        SensoryMotorMap.load(path)
    with zipfile.ZipFile(path, 'w') as zf:
        zf.writestr('weights.npy', b'not an array')
    with pytest.raises(MapFileError, match='x.npz'):
        SensoryMotorMap.load(path)


def test_failed_save_leaves_no_file(tmp_path, monkeypatch):
    smap, path = trained(tmp_path)
    before = path.read_bytes()

    def boom(*a, **k):
        raise OSError('disk full')
    monkeypatch.setattr(np, 'savez', boom)
    with pytest.raises(OSError, match='disk full'):
        smap.save(path)
    assert path.read_bytes() == before
    assert [p.name for p in path.parent.iterdir()] == ['m.npz']
