"""Compute costs for the benchmark report, measured side by side in one run.

- Map training throughput, ours vs MiniSom and SuSi on the same babbling data and schedules
  (`bench_sofm.time_ours` / `time_minisom` / `time_susi`, alternated, best of `repeats`),
  100 to 10,000 neurons.
- Winner search per query against neurons (ours `SensoryMotorMap.winner`, MiniSom `winner`).
- Input dimension: training and winner cost against n_u at a fixed lattice (synthetic inputs:
  the cost does not depend on the values).
- Detector ms per frame on frames the simulator rendered (and the render itself, from
  `bench_sim.camera_rtf`), and the cost of one rendered observation against cameras.
- Costs are CPU time of this process (robust on a shared machine), wall time beside them
  where it matters.
- `loglog_exponent`: the slope of log(cost) against log(size) by least squares.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from softarm_control.bench import sofm as bench_sofm
from softarm_control.experiment.progress import Progress
from softarm_control.learning.sofm import MapConfig, MapDims, SensoryMotorMap


def loglog_exponent(sizes, costs) -> float:
    """b of cost ~ a * size^b, least squares on log-log (nan with fewer than 2 points)."""
    x, y = np.asarray(sizes, dtype=np.float64), np.asarray(costs, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2:
        return float('nan')
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def cpu_and_wall(seconds) -> tuple[float, float]:
    """(cpu s, wall s) from bench_sofm's timings ((cpu, wall) pair; a float is wall only)."""
    t = np.atleast_1d(np.asarray(seconds, dtype=np.float64))
    return float(t[0]), float(t[-1])


class Clocks:
    """CPU (this process) and wall time since construction: on a shared machine the CPU time
    is the robust figure, the wall time what a user waits."""

    def __init__(self) -> None:
        self.cpu0, self.wall0 = time.process_time(), time.perf_counter()

    def elapsed(self) -> tuple[float, float]:
        return time.process_time() - self.cpu0, time.perf_counter() - self.wall0


def square_lattice(neurons: int) -> list[int]:
    side = int(round(np.sqrt(neurons)))
    return [side, side]


def _map_config(lattice: list[int], steps: int, seed: int) -> MapConfig:
    return bench_sofm.map_config(lattice, steps, seed)   # the comparison's settings


def training_throughput(neurons: list[int], steps: int, repeats: int, seed: int,
                        progress: bool) -> list[dict[str, Any]]:
    """Updates per CPU second of our map, of MiniSom and of SuSi per lattice size, same data,
    alternated (best of `repeats`); the wall-clock ratio as well."""
    r, theta, u = bench_sofm.babbling_data(steps, seed)
    rows = []
    bar = Progress(len(neurons), 'throughput ours vs minisom', enabled=progress)
    for k, n in enumerate(neurons):
        rows.append(bench_sofm.compare(square_lattice(n), r, theta, u, repeats, seed))
        bar.update(k + 1, f'{n} neurons')
    bar.close()
    return rows


def winner_search(neurons: list[int], queries: int, repeats: int, seed: int,
                  progress: bool) -> list[dict[str, Any]]:
    """CPU microseconds per winner query (full input, and the reach path on r), ours vs
    MiniSom, best of `repeats` passes over the same queries."""
    from minisom import MiniSom
    rng = np.random.default_rng(seed)
    rows = []
    bar = Progress(len(neurons), 'winner search', enabled=progress)
    for k, n in enumerate(neurons):
        lattice = square_lattice(n)
        smap = SensoryMotorMap(_map_config(lattice, 10, seed), MapDims('planar', 2, 3, 3))
        xs = rng.uniform(0, 1, (queries, 5))
        som = MiniSom(lattice[0], lattice[1], 5, random_seed=seed)
        som._weights = smap.weights.reshape(lattice[0], lattice[1], 5).copy()

        def ours() -> float:
            t0 = time.process_time()
            for x in xs:
                smap.winner(x)
            return time.process_time() - t0

        def reach() -> float:
            t0 = time.process_time()
            for x in xs:
                smap.visual_winner(x[:2])
            return time.process_time() - t0

        def theirs() -> float:
            t0 = time.process_time()
            for x in xs:
                som.winner(x)
            return time.process_time() - t0

        t_o, t_r, t_m = [], [], []
        for _ in range(max(1, repeats)):
            t_o.append(ours())
            t_r.append(reach())
            t_m.append(theirs())
        rows.append({'neurons': int(np.prod(lattice)),
                     'ours_us': 1e6 * min(t_o) / queries,
                     'ours_reach_us': 1e6 * min(t_r) / queries,
                     'minisom_us': 1e6 * min(t_m) / queries})
        bar.update(k + 1, f'{n} neurons')
    bar.close()
    return rows


def input_dimension(dims: list[int], neurons: int, steps: int, repeats: int, seed: int,
                    progress: bool) -> list[dict[str, Any]]:
    """Training CPU us/update and winner us/query against the input dimension n_u (half
    visual, half joints), ours and MiniSom side by side, at a fixed lattice."""
    from minisom import MiniSom
    rng = np.random.default_rng(seed)
    lattice = square_lattice(neurons)
    rows = []
    bar = Progress(len(dims), 'input dimension', enabled=progress)
    for k, nu in enumerate(dims):
        nr, nj = max(1, nu // 2), max(1, nu - nu // 2)
        r = rng.uniform(0, 1, (steps, nr))
        theta = rng.uniform(-1, 1, (steps, nj))
        u = rng.uniform(0, 1, (steps, 3))
        cfg = _map_config(lattice, steps, seed)
        data = np.concatenate([r, cfg.theta_weight * theta], axis=1)

        def ours() -> float:
            smap = SensoryMotorMap(cfg, MapDims('synthetic', nr, nj, 3))
            t0 = time.process_time()
            for i in range(steps):
                smap.train_step(r[i], theta[i], u[i])
            return time.process_time() - t0

        t_ours, t_theirs = [], []
        for _ in range(max(1, repeats)):
            t_ours.append(ours())
            t_theirs.append(cpu_and_wall(bench_sofm.time_minisom(cfg, data)[0])[0])
        smap = SensoryMotorMap(cfg, MapDims('synthetic', nr, nj, 3))
        som = MiniSom(lattice[0], lattice[1], nr + nj, random_seed=seed)
        t0 = time.process_time()
        for x in data:
            smap.winner(x)
        t_win = time.process_time() - t0
        t0 = time.process_time()
        for x in data:
            som.winner(x)
        t_win_m = time.process_time() - t0
        rows.append({'input_dim': nr + nj, 'neurons': int(np.prod(lattice)),
                     'ours_us_per_update': 1e6 * min(t_ours) / steps,
                     'minisom_us_per_update': 1e6 * min(t_theirs) / steps,
                     'ours_winner_us': 1e6 * t_win / steps,
                     'minisom_winner_us': 1e6 * t_win_m / steps})
        bar.update(k + 1, f'n_u {nr + nj}')
    bar.close()
    return rows


class CameraSubset:
    """An arm seen through a chosen list of its cameras (names may repeat: k frames of the
    same scene cost what k cameras cost). Everything else is the arm's."""

    def __init__(self, arm, names: list[str]) -> None:
        self._arm = arm
        self.camera_names = tuple(names)

    def __getattr__(self, name: str):
        return getattr(self._arm, name)


def detector_costs(arms: list[str], frames: int, render_seconds: float, progress: bool,
                   repeat: int = 5) -> list[dict[str, Any]]:
    """Per arm: detector ms per frame (wall and CPU, all three objects) on rendered frames of
    random settled postures, timed by `bench_detector.time_detection` (the configured centroid
    and downscale, one OpenCV thread), and render ms per frame in the same run
    (`bench_sim.camera_rtf`)."""
    from softarm_control.bench import detector as bench_detector
    from softarm_control.bench import sim as bench_sim
    from softarm_control.vision.detector import DetectorConfig
    from softarm_sim.arms import make_arm
    cfg = DetectorConfig()
    rows = []
    bar = Progress(len(arms), 'detector', enabled=progress)
    for k, name in enumerate(arms):
        arm = make_arm(name)
        rng = np.random.default_rng(0)
        images = []
        for _ in range(max(1, frames // len(arm.camera_names))):
            arm.apply_motor(rng.uniform(0, 1, arm.n_motors))
            arm.settle()
            images += [arm.render(cam) for cam in arm.camera_names]
        cameras = len(arm.camera_names)
        arm.close()
        timed = bench_detector.time_detection(images, repeat)
        row = next(r for r in timed if r['centroid'] == cfg.centroid
                   and r['downscale'] == cfg.downscale and r['opencv_threads'] == 1)
        _rtf, render_ms = bench_sim.camera_rtf(name, render_seconds)
        rows.append({'arm': name, 'cameras': cameras, 'centroid': cfg.centroid,
                     'width': int(images[0].shape[1]), 'height': int(images[0].shape[0]),
                     'frames': len(images) * repeat, 'detect_ms_median': row['median_ms'],
                     'detect_ms_p95': row['p95_ms'], 'detect_cpu_ms_median': row['cpu_median_ms'],
                     'markers_per_frame': row['markers_per_frame'],
                     'render_ms_per_frame': float(render_ms),
                     'detect_over_render': row['median_ms'] / float(render_ms)})
        bar.update(k + 1, name)
    bar.close()
    return rows


def observation_vs_cameras(arm_name: str, counts: list[int], observations: int,
                           progress: bool) -> list[dict[str, Any]]:
    """CPU ms per rendered observation (render + detect every camera) against the number of
    camera frames per observation (the arm's cameras cycled to reach the count); wall too."""
    from softarm_control.vision.rendered_observer import RenderedObserver
    from softarm_sim.arms import make_arm
    arm = make_arm(arm_name)
    rng = np.random.default_rng(0)
    rows = []
    bar = Progress(len(counts), f'observation vs cameras ({arm_name})', enabled=progress)
    for k, n in enumerate(counts):
        names = [arm.camera_names[i % len(arm.camera_names)] for i in range(n)]
        view = CameraSubset(arm, names)
        observer = RenderedObserver()
        observer.observe(view, 'hand')                 # renderer creation, not timed
        cpu = wall = 0.0
        for _ in range(observations):
            arm.apply_motor(rng.uniform(0, 1, arm.n_motors))
            arm.step(20)                               # a new scene: the cache must miss
            clocks = Clocks()
            observer.observe(view, 'hand')
            c, w = clocks.elapsed()
            cpu, wall = cpu + c, wall + w
        # rendering runs on the GPU driver (Mesa llvmpipe: CPU threads of this process), so
        # the CPU figure can exceed the wall one
        rows.append({'arm': arm_name, 'camera_frames': n,
                     'ms_per_observation': 1e3 * cpu / observations,
                     'wall_ms_per_observation': 1e3 * wall / observations})
        bar.update(k + 1, f'{n} frames')
    bar.close()
    arm.close()
    return rows
