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
