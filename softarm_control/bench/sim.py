"""Simulator benchmark: `python -m softarm_control.bench.sim [--seconds S] [--arms ...]`.

Measured in one run, per arm:
- physics real-time factor without cameras (random motor command every 0.5 s simulated);
- real-time factor with every camera rendered at 10 Hz of simulated time (synchronous:
  step 0.1 s, render all cameras, repeat), and ms per rendered frame;
- the SimRunner at speed_factor 1 with cameras at 10 Hz (physics and render threads, as the
  node runs): the state (joint_states) rate it holds, its largest wall-clock gap, frames
  rendered / dropped, and ms per frame under that load.
Timings are wall clock on this machine; run it on an otherwise idle machine.
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time

import numpy as np

from softarm_core.arms import ARMS
from softarm_sim.arms import load_arm_config, make_arm
from softarm_sim.sim_runner import SimRunner


def physics_rtf(name: str, sim_seconds: float, seed: int = 0) -> tuple[float, float]:
    """(real-time factor by wall clock, by this process's CPU time: the idle-machine figure)."""
    arm = make_arm(name, load_arm_config(name))
    rng = np.random.default_rng(seed)
    dt = arm.model.opt.timestep
    chunk = int(round(0.5 / dt))
    n_chunks = max(1, int(round(sim_seconds / 0.5)))
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_chunks):
        arm.apply_motor(rng.uniform(size=arm.n_motors))
        arm.step(chunk)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    sim = n_chunks * chunk * dt
    return sim / wall, sim / max(cpu, 1e-9)


def camera_rtf(name: str, sim_seconds: float, rate_hz: float = 10.0,
               seed: int = 0) -> tuple[float, float]:
    """(real-time factor, ms per rendered camera frame) rendering every camera at rate_hz."""
    arm = make_arm(name, load_arm_config(name))
    rng = np.random.default_rng(seed)
    dt = arm.model.opt.timestep
    chunk = int(round(1.0 / rate_hz / dt))
    n_frames = max(1, int(round(sim_seconds * rate_hz)))
    for cam in arm.camera_names:          # GL context and renderer creation not timed
        arm.render(cam)
    render_s = 0.0
    t0 = time.perf_counter()
    for i in range(n_frames):
        if i % 5 == 0:
            arm.apply_motor(rng.uniform(size=arm.n_motors))
        arm.step(chunk)
        r0 = time.perf_counter()
        for cam in arm.camera_names:
            arm.render(cam)
        render_s += time.perf_counter() - r0
    wall = time.perf_counter() - t0
    arm.close()
    return n_frames * chunk * dt / wall, 1e3 * render_s / (n_frames * len(arm.camera_names))


def runner_held(name: str, wall_seconds: float, rate_hz: float = 10.0) -> dict[str, float]:
    """Run the SimRunner in real time with cameras; the state rate it holds."""
    arm = make_arm(name, load_arm_config(name))
    stamps: list[float] = []
    frames: list[int] = []
    lock = threading.Lock()

    def on_frames(stamp: int, images: dict) -> None:
        with lock:
            frames.append(stamp)

    runner = SimRunner(arm, speed_factor=1.0, state_rate_hz=250.0, camera_rate_hz=rate_hz,
                       on_state=lambda s: stamps.append(time.perf_counter()), on_frames=on_frames)
    runner.start()
    time.sleep(wall_seconds)
    runner.stop()
    if runner.error is not None:
        raise RuntimeError(f'{name}: the runner failed: {runner.error!r}')
    t = np.array(stamps[len(stamps) // 10:])          # skip the start (renderer creation)
    gaps = np.diff(t)
    s = runner.stats
    return {'state_hz': (len(t) - 1) / (t[-1] - t[0]), 'max_gap_ms': 1e3 * gaps.max(),
            'p99_gap_ms': 1e3 * np.percentile(gaps, 99), 'rtf': s.real_time_factor,
            'frames': s.frames, 'dropped': s.frames_dropped,
            'ms_per_frame': s.ms_per_camera_frame(len(arm.camera_names))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m softarm_control.bench.sim',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--arms', nargs='+', default=list(ARMS), choices=ARMS)
    parser.add_argument('--seconds', type=float, default=10.0,
                        help='simulated seconds per physics measurement (default 10)')
    parser.add_argument('--camera-seconds', type=float, default=3.0,
                        help='simulated s with cameras, and wall s of the real-time run (3)')
    args = parser.parse_args(argv)
    rows = []
    for name in args.arms:
        print(f'[bench_sim] {name}: physics ...', file=sys.stderr, flush=True)
        rtf, rtf_cpu = physics_rtf(name, args.seconds)
        print(f'[bench_sim] {name}: cameras ...', file=sys.stderr, flush=True)
        rtf_cam, ms_frame = camera_rtf(name, args.camera_seconds)
        print(f'[bench_sim] {name}: real-time run ...', file=sys.stderr, flush=True)
        held = runner_held(name, args.camera_seconds)
        rows.append((name, rtf, rtf_cpu, rtf_cam, ms_frame, held))
    n_cams = {name: len(make_arm(name).camera_names) for name in args.arms}
    print('\nsoftarm_sim benchmark (640x480 frames, cameras at 10 Hz of simulated time)')
    print(f'{"arm":8} {"cams":>4} {"RTF no cam":>10} {"(CPU)":>6} {"RTF cams":>9} {"ms/frame":>8} | '
          f'{"real time: js Hz":>16} {"p99 gap ms":>10} {"max gap ms":>10} {"RTF":>5} '
          f'{"frames":>6} {"dropped":>7} {"ms/frame":>8}')
    for name, rtf, rtf_cpu, rtf_cam, ms_frame, h in rows:
        print(f'{name:8} {n_cams[name]:>4} {rtf:>10.1f} {rtf_cpu:>6.0f} {rtf_cam:>9.1f} {ms_frame:>8.1f} | '
              f'{h["state_hz"]:>16.1f} {h["p99_gap_ms"]:>10.1f} {h["max_gap_ms"]:>10.1f} '
              f'{h["rtf"]:>5.2f} {h["frames"]:>6} {h["dropped"]:>7} {h["ms_per_frame"]:>8.1f}')
    print('goal: RTF without cameras >= 20; joint_states >= 100 Hz held while rendering')
    print('(CPU): simulated s per CPU s of this process, what an idle machine would give; '
          f'load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    return 0


if __name__ == '__main__':
    sys.exit(main())
