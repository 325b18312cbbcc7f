"""bench_compute / bench_latency pure helpers: exponent fit, latency pairing."""

from __future__ import annotations

import math

import numpy as np

from softarm_control.bench.compute import loglog_exponent
from softarm_control.bench.latency import pair_latencies


def test_loglog_exponent_recovers_a_power_law() -> None:
    n = np.array([100, 400, 1600, 6400])
    assert math.isclose(loglog_exponent(n, 3e-6 * n ** 1.5), 1.5, rel_tol=1e-9)
    assert math.isnan(loglog_exponent([10], [1.0]))


def test_pair_latencies_interpolates_sim_time_and_pairs_by_order() -> None:
    # sim time runs at half speed from wall 10 s: sim 0 s at wall 10 s, sim 1 s at wall 12 s
    clock = [(10.0, 0), (12.0, 1_000_000_000)]
    pixels = [(11.2, 500_000_000), (11.25, 500_000_000), (13.0, 2_000_000_000)]
    lat = pair_latencies(clock, pixels, motors=[11.3, 11.9], finals=[11.1, 11.4])
    assert np.allclose(lat['target_px'], [0.2])       # image at wall 11.0; later out of range
    assert np.allclose(lat['motor_command'], [0.3])
    assert np.allclose(lat['final_command'], [0.4])


def test_susi_is_driven_as_its_own_online_step_with_our_schedules() -> None:
    """time_susi: one sample per update in our order, SuSi's own step (every neuron, its
    pseudo-Gaussian exp(-d^2 / 2 sigma^2)), our eps / sigma schedules: from the same start it
    equals a plain numpy online SOM, and it learns as MiniSom does on the same data."""
    import itertools

    from softarm_control.bench import sofm as bench_sofm
    from softarm_control.bench.compute import _map_config
    rng = np.random.default_rng(3)
    r, theta = rng.random((300, 2)), rng.random((300, 3))
    cfg = _map_config([6, 5], 300, 2)
    data = np.concatenate([r, cfg.theta_weight * theta], axis=1)
    _t, w = bench_sofm.time_susi(cfg, data)

    expect = np.random.default_rng(cfg.seed).random((6 * 5, data.shape[1]))
    grid = np.array(list(itertools.product(range(6), range(5))), dtype=float)
    for t, x in enumerate(data):
        bmu = grid[np.argmin(np.linalg.norm(expect - x, axis=1))]
        h = np.exp(-np.sum((grid - bmu) ** 2, axis=1) / (2 * cfg.sigma.at(t) ** 2))
        expect += cfg.eps.at(t) * h[:, None] * (x - expect)
    np.testing.assert_allclose(w, expect, rtol=0, atol=1e-12)

    _t, som = bench_sofm.time_minisom(cfg, data)
    qe_minisom = bench_sofm.quantization_error(som.get_weights().reshape(-1, data.shape[1]),
                                               data)
    assert bench_sofm.quantization_error(w, data) < 1.2 * qe_minisom
