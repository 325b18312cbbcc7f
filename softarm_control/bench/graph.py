"""Graph throughput: babbling steps per second through the node graph, beside in-process.

Measured in one run, on one arm:
- in-process: `softarm experiment --vision rendered`'s babbling (the same `babble` loop, the
  arm settled in-process, every camera rendered and detected, the map trained): steps/s;
- graph: `launch/sim.sh <arm>` with `softarm_sim` at `speed_factor` 0 (lock-step cameras,
  the camera trigger), target_detector, sofm_controller babbling (service set_babble),
  cerebellar_corrector (disabled, as the demo's experiment has it while babbling: passing
  V_s through), every node its own process over DDS, in a
  fresh ROS domain. A probe counts `motor_command` (one per babbling step) over `steps`
  steps after a warm-up.

Per babbling step of the graph, wall ms: physics and render from the simulator's
diagnostics (its own stopwatches), map update from sofm_controller's progress line,
detection timed here on frames of the arm (`MarkerDetector` on every camera, once per step:
the capture); transport is what is left of the step (DDS hops, serialization, the nodes'
Python callbacks). CPU share of every node process (psutil: user + system of the process and
its children, per wall second) while babbling and while idle (babbling off, the simulator
still rendering its periodic frames at rest).
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from softarm_control.bench.launched import GRAPH, launched_graph, not_started, wait_for_graph

_PID = re.compile(r'started (\w+) \(pid (\d+)\)')
_UPDATE_MS = re.compile(r'map update ([0-9.]+) ms')


def inprocess_babbling(arm: str, steps: int, seed: int) -> dict[str, Any]:
    """Steps per second of the in-process rendered babbling (`softarm experiment`'s loop)."""
    from softarm_control.bench.accuracy import experiment_args
    from softarm_control.cli.experiment import make_context
    from softarm_control.learning.babbling import babble
    from softarm_control.learning.sofm import MapDims, SensoryMotorMap
    from softarm_control.vision.observation import visual_dims

    ctx = make_context(experiment_args(arm, 'rendered', seed, steps, 1))
    a = ctx.arm
    smap = SensoryMotorMap(ctx.config.map, MapDims(a.name, visual_dims(a), len(a.joint_names),
                                                   a.n_motors))
    t0 = time.perf_counter()
    result = babble(a, smap, ctx.observer, steps, ctx.rngs['babble'], progress=False)
    wall = time.perf_counter() - t0
    return {'steps': steps, 'wall_s': wall, 'steps_per_s': steps / wall,
            'updates': result.updates}


def detection_ms(arm: str, frames: int = 10) -> float:
    """Wall ms to detect the markers in one frame of every camera of `arm`."""
    from softarm_control.vision.detector import MarkerDetector
    from softarm_sim.arms import load_arm_config, make_arm
    a = make_arm(arm, load_arm_config(arm))
    try:
        images = [a.render(c) for c in a.camera_names]
    finally:
        a.close()
    detector = MarkerDetector()
    detector.detect(images[0])
    t0 = time.perf_counter()
    for _ in range(frames):
        for img in images:
            detector.detect(img)
    return 1e3 * (time.perf_counter() - t0) / frames


def _pids(log_path: Path) -> dict[str, int]:
    text = log_path.read_text(errors='replace')
    return {m.group(1): int(m.group(2)) for m in _PID.finditer(text)}


def _cpu_s(pids: dict[str, int]) -> dict[str, float]:
    """User + system CPU s of each node process and its children (0 for one gone)."""
    import psutil
    out = {}
    for name, pid in pids.items():
        total = 0.0
        try:
            proc = psutil.Process(pid)
            for p in [proc, *proc.children(recursive=True)]:
                t = p.cpu_times()
                total += t.user + t.system
        except psutil.Error:
            pass
        out[name] = total
    return out


def _share(before: dict[str, float], after: dict[str, float], wall: float) -> dict[str, float]:
    return {k: 100.0 * (after[k] - before.get(k, 0.0)) / wall for k in after}


def measure_graph(arm: str, steps: int, seed: int, log: Callable[[str], None],
                  warmup_steps: int = 20, idle_s: float = 10.0,
                  startup_timeout_s: float = 120.0) -> dict[str, Any]:
    """Both rates, the per-step split and the CPU shares; {'available': False, ...} if the
    graph cannot run."""
    log(f'graph: in-process rendered babbling, {steps} steps ({arm})')
    inproc = inprocess_babbling(arm, steps, seed)
    log(f'graph: in-process {inproc["steps_per_s"]:.1f} steps/s; starting the graph')
    with tempfile.TemporaryDirectory(prefix='softarm-bench-graph-') as tmp:
        tmp_path = Path(tmp)
        params = tmp_path / 'bench.yaml'
        params.write_text(
            'softarm_sim:\n  ros__parameters:\n    speed_factor: 0.0\n'
            f'sofm_controller:\n  ros__parameters:\n    mode: reach\n    babble_seed: {seed}\n'
            f'    progress_every: {max(1, steps // 4)}\n'
            # as the demo babbles: the experiment switches the cerebellar stage off
            'cerebellar_corrector:\n  ros__parameters:\n    enabled: false\n')
        log_path = tmp_path / 'sim.sh.log'
        run_dir = tmp_path / 'run'
        with launched_graph(arm, params, run_dir, log_path, startup_timeout_s) as (proc, domain):
            if domain is None:
                return not_started(log_path)
            graph = _probe(proc, log_path, run_dir, domain, steps, warmup_steps, idle_s,
                           startup_timeout_s, log)
    if not graph.get('available'):
        return graph
    det = detection_ms(arm)
    per_step = graph['per_step_ms']
    per_step['detection'] = det
    accounted = sum(v for k, v in per_step.items() if k != 'step' and v == v)
    per_step['transport and the rest'] = per_step['step'] - accounted
    graph['inprocess'] = inproc
    graph['ratio'] = graph['steps_per_s'] / inproc['steps_per_s']
    graph['arm'] = arm
    return graph


def _probe(proc, log_path: Path, run_dir: Path, domain: int, steps: int, warmup_steps: int,
           idle_s: float, startup_timeout_s: float, log: Callable[[str], None]) -> dict[str, Any]:
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import SetBool

    from softarm_control.ros.graph_probe import GraphProbe
    from softarm_control.ros.runtime import qos_profile
    from softarm_msgs import names, qos

    motors: list[float] = []
    diag: list[tuple[float, float, float]] = []   # (received, physics_s, render_s)
    lock = threading.Lock()

    def on_motor(_m) -> None:
        with lock:
            motors.append(time.monotonic())

    def on_diag(m) -> None:
        for status in m.status:
            values = {kv.key: kv.value for kv in status.values}
            if status.name == 'softarm_sim' and 'physics_s' in values:
                with lock:
                    diag.append((time.monotonic(), float(values['physics_s']),
                                 float(values['render_s'])))

    def sim_times(t: float) -> np.ndarray:
        """(physics_s, render_s) of the simulator at wall time t (diagnostics come once a
        wall second: interpolated between them)."""
        with lock:
            d = np.array(diag)
        return np.array([np.interp(t, d[:, 0], d[:, 1]), np.interp(t, d[:, 0], d[:, 2])])

    def wait_steps(n: int, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if proc.poll() is not None:
                return False
            with lock:
                if len(motors) >= n:
                    return True
            time.sleep(0.05)
        return False

    with GraphProbe(domain, name='bench_graph_probe') as probe:
        why = wait_for_graph(probe, proc, log_path, [names.MOTOR_COMMAND, names.DIAGNOSTICS,
                                                     names.CAMERA_TRIGGER], startup_timeout_s)
        if why is not None:
            return {'available': False, 'reason': why}
        node = probe.node
        subs = [node.create_subscription(Float64MultiArray, names.MOTOR_COMMAND, on_motor,
                                         qos_profile(qos.COMMAND)),
                node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, on_diag,
                                         qos_profile(qos.DIAGNOSTICS))]
        pids = {n: p for n, p in _pids(log_path).items() if n in GRAPH}
        time.sleep(2.0)                       # every node up and spinning
        probe.call(names.SOFM_SET_BABBLE, SetBool, SetBool.Request(data=True), timeout=10.0)
        if not wait_steps(warmup_steps, 120.0):
            return {'available': False, 'reason': 'no babbling: '
                    + log_path.read_text(errors='replace')[-800:]}
        with lock:
            n0, t0 = len(motors), motors[-1]
        cpu0 = _cpu_s(pids)
        log(f'graph: babbling {steps} steps through the graph')
        if not wait_steps(n0 + steps, 60.0 + steps):
            return {'available': False, 'reason': f'babbling stalled after {len(motors)} '
                    'steps: ' + log_path.read_text(errors='replace')[-800:]}
        with lock:
            n1, t1 = len(motors), motors[-1]
        cpu1 = _cpu_s(pids)
        time.sleep(1.5)                       # the diagnostics after the window's end
        extra = sim_times(t1) - sim_times(t0)
        wall = t1 - t0
        babble_cpu = _share(cpu0, cpu1, wall)
        probe.call(names.SOFM_SET_BABBLE, SetBool, SetBool.Request(data=False), timeout=10.0)
        time.sleep(2.0)
        i0, w0 = _cpu_s(pids), time.monotonic()
        time.sleep(idle_s)
        idle_cpu = _share(i0, _cpu_s(pids), time.monotonic() - w0)
        for sub in subs:
            node.destroy_subscription(sub)
    n = n1 - n0
    update_ms = float('nan')
    ctl_log = run_dir / 'sofm_controller.log'
    if ctl_log.is_file():
        found = _UPDATE_MS.findall(ctl_log.read_text(errors='replace'))
        if found:
            update_ms = float(found[-1])
    return {'available': True, 'steps': n, 'wall_s': wall, 'steps_per_s': n / wall,
            'per_step_ms': {'step': 1e3 * wall / n, 'physics': 1e3 * extra[0] / n,
                            'render': 1e3 * extra[1] / n, 'map update': update_ms},
            'cpu_pct_babbling': babble_cpu, 'cpu_pct_idle': idle_cpu,
            'idle_s': idle_s, 'nodes': sorted(pids)}


def table(result: dict[str, Any]) -> str:
    """Plain-text summary (the report renders its own markdown)."""
    if not result.get('available'):
        return f'graph throughput: not measured ({result.get("reason")})'
    ip = result['inprocess']
    lines = [f"babbling, {result['arm']}: graph {result['steps_per_s']:.1f} steps/s "
             f"({result['steps']} steps, {result['wall_s']:.1f} s), in-process rendered "
             f"{ip['steps_per_s']:.1f} steps/s ({ip['steps']} steps, {ip['wall_s']:.1f} s): "
             f"ratio {result['ratio']:.2f}",
             'per step, wall ms: ' + ', '.join(f'{k} {v:.2f}'
                                               for k, v in result['per_step_ms'].items()),
             'CPU % of a core, babbling / idle: ' + ', '.join(
                 f"{k} {result['cpu_pct_babbling'][k]:.1f} / {result['cpu_pct_idle'][k]:.1f}"
                 for k in result['nodes'])]
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    import argparse
    parser = argparse.ArgumentParser(prog='python -m softarm_control.bench.graph',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--arm', default='planar', choices=('planar', 'limb3d', 'softarm'))
    parser.add_argument('--steps', type=int, default=300)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--idle-s', type=float, default=10.0)
    args = parser.parse_args(argv)
    result = measure_graph(args.arm, args.steps, args.seed,
                           lambda t: print(f'[bench_graph] {t}', file=sys.stderr, flush=True),
                           idle_s=args.idle_s)
    print(table(result))
    print(f'load average at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores')
    return 0 if result.get('available') else 1


if __name__ == '__main__':
    sys.exit(main())
