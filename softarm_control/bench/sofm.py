"""Training throughput of the map vs MiniSom and SuSi, side by side in one run.

    python -m softarm_control.bench.sofm [--steps 3000] [--repeats 3] [--sizes 10x10,20x20,40x40]

Like with like: the same babbling data (U = [r, theta_weight * Theta] from the planar arm,
recorded once), the same lattice, the same number of single-sample updates in the same order,
the same Gaussian neighbourhood and the same exponential eps / sigma schedules (given to
MiniSom as its decay callables). MiniSom learns only the input weights; our map also learns V
(eq. 4) in every update, so it does more work per update. Each size is timed `repeats` times,
alternating the two, and the best time of each is reported (the machine is shared and noisy).
The quantization error of both trained maps is printed as a check that they learned alike.

Our update touches only the lattice window where the neighbourhood h > 1e-20
(`SensoryMotorMap.H_CUTOFF_SIGMAS`, about 9.6 sigma). Beyond it a neuron would move by less
than 1e-20 of |u - w|, far below a double's rounding of weights of order one (the inputs are
normalized), so the result equals the full update (test_sofm compares the two), while MiniSom
updates every neuron. That saving grows with the lattice, so `time_ours(..., truncate=False)`
also times our full update, and the untruncated ratio is reported beside the truncated one.
SuSi, the faster of the two other online SOM libraries on the registries that were tried
(sklearn-som, SuSi), is timed the same way in the same online mode (`time_susi`).
Times are CPU time of this process (`time.process_time`, all threads), which other jobs on a
shared machine disturb far less than wall time; the wall-time ratio is printed as well.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from softarm_control.experiment.scoring import seed_streams
from softarm_control.learning.sofm import MapConfig, MapDims, SensoryMotorMap
from softarm_control.vision.observation import ProjectedObserver, visual_dims


def babbling_data(steps: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(r (n, 2), theta (n, 3), u (n, 3)) from `steps` planar babbling movements."""
    from softarm_control.learning.babbling import random_motor
    from softarm_sim.arms import make_arm
    arm = make_arm('planar')
    rng = seed_streams(seed)['babble']
    observer = ProjectedObserver(0.5, seed=seed)
    rs, thetas, us = [], [], []
    while len(rs) < steps:
        u = random_motor(rng, arm.n_motors)
        arm.apply_motor(u)
        arm.settle()
        r = observer.observe(arm, 'hand')
        if r is not None:
            rs.append(r)
            thetas.append(arm.joint_angles())
            us.append(u)
    assert visual_dims(arm) == 2
    return np.array(rs), np.array(thetas), np.array(us)


def exp_decay(end: float) -> Callable[[float, int, int], float]:
    """MiniSom decay callable (start, t, max_iter) with the map's Schedule formula."""
    def decay(start: float, t: int, max_iter: int) -> float:
        return start * (end / start) ** (min(t, max_iter - 1) / max(max_iter - 1, 1))
    return decay


def _clocks() -> np.ndarray:
    return np.array([time.process_time(), time.perf_counter()])


#: a window radius in sigmas no lattice reaches: every neuron is updated
FULL_UPDATE_SIGMAS = 1e9


def time_ours(cfg: MapConfig, r, theta, u, truncate: bool = True,
              ) -> tuple[np.ndarray, SensoryMotorMap]:
    """((cpu s, wall s), trained map); truncate=False: every neuron updated in every step,
    as MiniSom does."""
    smap = SensoryMotorMap(cfg, MapDims('planar', r.shape[1], theta.shape[1], u.shape[1]))
    if not truncate:
        smap.H_CUTOFF_SIGMAS = FULL_UPDATE_SIGMAS
    start = _clocks()
    for i in range(len(r)):
        smap.train_step(r[i], theta[i], u[i])
    return _clocks() - start, smap


def time_minisom(cfg: MapConfig, data: np.ndarray):
    from minisom import MiniSom
    if len(cfg.lattice) != 2:
        raise ValueError('MiniSom lattices are 2-D')
    som = MiniSom(cfg.lattice[0], cfg.lattice[1], data.shape[1], sigma=cfg.sigma_start,
                  learning_rate=cfg.eps_start, decay_function=exp_decay(cfg.eps_end),
                  neighborhood_function='gaussian', random_seed=cfg.seed)
    # MiniSom 2.3.6 takes a callable for eps only; its sigma decay is looked up by name at
    # construction, so the same exponential schedule is set on the attribute it calls.
    som._sigma_decay_function = exp_decay(cfg.sigma_end)
    start = _clocks()
    som.train(data, len(data), random_order=False)
    return _clocks() - start, som


def time_susi(cfg: MapConfig, data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((cpu s, wall s), trained weights (neurons, dim)) of SuSi's online SOM.

    SuSi (`susi.SOMClustering`, train_mode_unsupervised="online") draws a random sample in
    every step and has its own schedules; here its own per-step primitives (`get_bmu`, its
    pseudo-Gaussian `_get_nbh_distance_weight_matrix`, `modify_weight_matrix_online`, exactly
    what its online loop calls) run on our data in our order with our eps / sigma schedules,
    one sample per update, from a seeded uniform start (its "random" init, seeded). The
    schedules are computed before the clock starts; SuSi updates every neuron.
    """
    import itertools

    import susi
    from susi.SOMUtils import modify_weight_matrix_online
    if len(cfg.lattice) != 2:
        raise ValueError('SuSi lattices are 2-D')
    rows, cols = cfg.lattice
    som = susi.SOMClustering(n_rows=rows, n_columns=cols, random_state=cfg.seed,
                             nbh_dist_weight_mode='pseudo-gaussian')
    som.node_list_ = np.array(list(itertools.product(range(rows), range(cols))), dtype=int)
    weights = np.random.default_rng(cfg.seed).random((rows, cols, data.shape[1]))
    t = np.arange(len(data))
    eps, sigma = cfg.eps.at(t), cfg.sigma.at(t)
    start = _clocks()
    for i in range(len(data)):
        bmu = som.get_bmu(data[i], weights)
        h = som._get_nbh_distance_weight_matrix(sigma[i], bmu)
        weights = modify_weight_matrix_online(weights, dist_weight_matrix=h,
                                              true_vector=data[i], learning_rate=eps[i])
    return _clocks() - start, weights.reshape(-1, data.shape[1])


def quantization_error(weights: np.ndarray, data: np.ndarray) -> float:
    d = np.linalg.norm(data[:, None, :] - weights[None, :, :], axis=2)
    return float(d.min(axis=1).mean())


def map_config(lattice: list[int], steps: int, seed: int) -> MapConfig:
    """The comparison's map settings (the table's and the benchmark's)."""
    return MapConfig(lattice=lattice, steps=steps, sigma_start=max(lattice) / 4.0,
                     sigma_end=0.3, theta_weight=0.3, seed=seed)


def compare(lattice: list[int], r: np.ndarray, theta: np.ndarray, u: np.ndarray,
            repeats: int, seed: int) -> dict[str, Any]:
    """One lattice: our map (with its truncated neighbourhood, and with every neuron
    updated), MiniSom and SuSi trained on the same samples r (N, 2), theta (N, J), u (N, m)
    in the same order, the timings alternated, best of `repeats` (CPU seconds; the wall
    clock for the MiniSom ratio as well); updates per CPU second, speed-ups, quantization
    errors."""
    cfg = map_config(lattice, len(r), seed)
    data = np.concatenate([r, cfg.theta_weight * theta], axis=1)
    ours, full, theirs, susi = [], [], [], []       # (cpu s, wall s) per repeat
    for _ in range(max(1, repeats)):
        t, smap = time_ours(cfg, r, theta, u)
        ours.append(t)
        full.append(time_ours(cfg, r, theta, u, truncate=False)[0])
        t, som = time_minisom(cfg, data)
        theirs.append(t)
        t, w_susi = time_susi(cfg, data)
        susi.append(t)
    (o_cpu, o_wall), (m_cpu, m_wall) = np.min(ours, axis=0), np.min(theirs, axis=0)
    f_cpu, s_cpu = float(np.min(full, axis=0)[0]), float(np.min(susi, axis=0)[0])
    n = len(r)
    return {'neurons': int(np.prod(lattice)), 'lattice': list(lattice), 'updates': n,
            'ours_updates_per_s': n / o_cpu, 'minisom_updates_per_s': n / m_cpu,
            'speedup': m_cpu / o_cpu, 'speedup_wall': m_wall / o_wall,
            'ours_untruncated_updates_per_s': n / f_cpu, 'speedup_untruncated': m_cpu / f_cpu,
            'ours_us_per_update': 1e6 * o_cpu / n, 'minisom_us_per_update': 1e6 * m_cpu / n,
            'qe_ours': quantization_error(smap.weights, data),
            'qe_minisom': quantization_error(som.get_weights().reshape(-1, data.shape[1]),
                                             data),
            'susi_updates_per_s': n / s_cpu, 'speedup_susi': s_cpu / o_cpu,
            'speedup_susi_untruncated': s_cpu / f_cpu,
            'qe_susi': quantization_error(w_susi, data)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m softarm_control.bench.sofm',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=3000)
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--sizes', default='10x10,20x20,40x40')
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args(argv)
    sizes = [[int(n) for n in s.split('x')] for s in args.sizes.split(',')]
    print(f'recording {args.steps} planar babbling samples ...', file=sys.stderr)
    r, theta, u = babbling_data(args.steps, args.seed)
    print(f'{"neurons":>8} {"lattice":>8} {"ours upd/s":>11} {"minisom upd/s":>14} '
          f'{"speed-up":>9} {"(wall)":>7} {"susi upd/s":>11} {"speed-up":>9} '
          f'{"QE ours":>8} {"QE minisom":>11} {"QE susi":>8}')
    for lattice in sizes:
        row = compare(lattice, r, theta, u, args.repeats, args.seed)
        print(f'{row["neurons"]:>8} {"x".join(map(str, lattice)):>8} '
              f'{row["ours_updates_per_s"]:>11.0f} {row["minisom_updates_per_s"]:>14.0f} '
              f'{row["speedup"]:>8.2f}x {row["speedup_wall"]:>6.2f}x '
              f'{row["susi_updates_per_s"]:>11.0f} {row["speedup_susi"]:>8.2f}x '
              f'{row["qe_ours"]:>8.4f} {row["qe_minisom"]:>11.4f} {row["qe_susi"]:>8.4f}',
              flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
