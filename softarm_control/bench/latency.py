"""Node-graph latency over real DDS: camera frame -> target pixels -> motor_command -> command.

The graph is the launch script's (`launch/sim.sh <arm>`: softarm_sim with cameras,
target_detector, sofm_controller in reach mode, cerebellar_corrector), real processes in a
fresh ROS domain; a map trained in-process is handed to the controller through an extra
parameter file. A probe in the same domain records, with its receive time (wall clock):
`clock` (sim time -> wall time), `camera/<cam>/target_px` (stamp = the image's),
`motor_command` and the final command (`joint_command`, or `pressure_command` for softarm).
The sim/random_target service moves the target every `move_period_s` so the arm keeps moving.

Latency of an image with stamp S: wall(S) is interpolated from the clock messages; then
- to target_px: its receive time - wall(S);
- to motor_command: the first motor_command received after that target_px;
- to the final command: the first final command received after that motor_command.
Commands carry no stamp (std_msgs/Float64MultiArray), hence this pairing by order: while the
corrector interpolates a practice movement it publishes at its own rate, so the last figure
is then an upper bound on the pass-through, not a causal trace. The image stamp is the scene
instant, so every figure includes the render time. The script is always stopped (SIGINT, its
cleanup stops every node; SIGKILL by pid for any left after the grace period).
"""

from __future__ import annotations

import tempfile
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from softarm_control.bench.launched import GRAPH, launched_graph, not_started, wait_for_graph
from softarm_msgs import names


def percentiles_ms(values_s: list[float]) -> dict[str, Any]:
    v = 1e3 * np.asarray(values_s, dtype=np.float64)
    if v.size == 0:
        return {'n': 0, 'p50_ms': float('nan'), 'p99_ms': float('nan'), 'max_ms': float('nan')}
    return {'n': int(v.size), 'p50_ms': float(np.percentile(v, 50)),
            'p99_ms': float(np.percentile(v, 99)), 'max_ms': float(v.max())}


def pair_latencies(clock: list[tuple[float, int]], pixels: list[tuple[float, int]],
                   motors: list[float], finals: list[float]) -> dict[str, list[float]]:
    """Latencies (s) per image: clock [(wall, sim_ns)], pixels [(wall, stamp_ns)], motors and
    finals [wall] (receive times, any order). Images older than the first clock message or
    newer than the last are skipped (no interpolation outside the data)."""
    if len(clock) < 2:
        return {'target_px': [], 'motor_command': [], 'final_command': []}
    c = np.array(sorted(clock, key=lambda p: p[1]), dtype=np.float64)
    motors_a, finals_a = np.sort(np.asarray(motors)), np.sort(np.asarray(finals))
    out: dict[str, list[float]] = {'target_px': [], 'motor_command': [], 'final_command': []}
    seen: set[int] = set()
    for recv, stamp in sorted(pixels):
        if stamp in seen or not c[0, 1] <= stamp <= c[-1, 1]:
            continue                      # one sample per image (several cameras, repeats)
        seen.add(stamp)
        wall_s = float(np.interp(stamp, c[:, 1], c[:, 0]))
        out['target_px'].append(recv - wall_s)
        i = np.searchsorted(motors_a, recv)
        if i < motors_a.size:
            out['motor_command'].append(motors_a[i] - wall_s)
            j = np.searchsorted(finals_a, motors_a[i])
            if j < finals_a.size:
                out['final_command'].append(finals_a[j] - wall_s)
    return out


def _train_map(arm: str, steps: int, seed: int, path: Path) -> float:
    """Babble a map in-process and save it; returns the observed extent in pixels."""
    from softarm_control.bench import accuracy as ba
    from softarm_control.cli.experiment import make_context
    ctx = make_context(ba.experiment_args(arm, 'projected', seed, steps, 1))
    rec = ba.record_babbling(ctx, steps, progress=False)
    smap, _extent_m, extent_px = ba.train_on_prefix(ctx, rec, steps)
    smap.save(path)
    return extent_px


def measure_latency(arm: str, moves: int, babble_steps: int, seed: int,
                    log: Callable[[str], None], move_period_s: float = 2.0,
                    startup_timeout_s: float = 120.0) -> dict[str, Any]:
    """Run the graph and measure; {'available': False, 'reason': ...} if it cannot run."""
    nodes = GRAPH
    final_topic = names.command_topic(arm)
    with tempfile.TemporaryDirectory(prefix='softarm-bench-latency-') as tmp:
        tmp_path = Path(tmp)
        map_file = tmp_path / 'map.npz'
        log(f'latency: training a {babble_steps}-step map for the controller')
        extent_px = _train_map(arm, babble_steps, seed, map_file)
        params = tmp_path / 'bench.yaml'
        params.write_text(
            f'sofm_controller:\n  ros__parameters:\n    map_file: "{map_file}"\n'
            f'    mode: reach\n'
            f'cerebellar_corrector:\n  ros__parameters:\n'
            f'    workspace_extent_px: {extent_px:.6f}\n')
        log_path = tmp_path / 'sim.sh.log'
        log(f'latency: starting {" ".join(nodes)} with launch/sim.sh')
        with launched_graph(arm, params, tmp_path / 'run', log_path, startup_timeout_s,
                            only=nodes) as (proc, domain):
            if domain is None:
                return not_started(log_path)
            return _probe(proc, log_path, domain, arm, nodes, final_topic, moves,
                          move_period_s, startup_timeout_s, log)


def _probe(proc, log_path: Path, domain: int, arm: str, nodes: list[str], final_topic: str,
           moves: int, move_period_s: float, startup_timeout_s: float,
           log: Callable[[str], None]) -> dict[str, Any]:
    from geometry_msgs.msg import PointStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Image
    from std_msgs.msg import Float64MultiArray
    from std_srvs.srv import Trigger

    from softarm_control.ros.graph_probe import GraphProbe, GraphTimeout
    from softarm_control.ros.runtime import qos_profile
    from softarm_msgs import qos
    from softarm_msgs.convert import stamp_to_ns
    from softarm_sim.arms import make_arm

    cams = list(make_arm(arm).camera_names)
    pixel_topics = [names.pixel_point(c, 'target') for c in cams]
    wanted = [names.MOTOR_COMMAND, final_topic, *pixel_topics, names.CLOCK]
    clock: list[tuple[float, int]] = []
    pixels: list[tuple[float, int]] = []
    motors: list[float] = []
    finals: list[float] = []
    images: list[tuple[float, int]] = []
    lock = threading.Lock()
    with GraphProbe(domain, name='bench_latency_probe') as probe:
        why = wait_for_graph(probe, proc, log_path, wanted, startup_timeout_s)
        if why is not None:
            return {'available': False, 'reason': why}
        node = probe.node
        subs = [
            node.create_subscription(Clock, names.CLOCK, lambda m: _add(
                lock, clock, (time.monotonic(), stamp_to_ns(m.clock))), qos_profile(qos.CLOCK)),
            node.create_subscription(Float64MultiArray, names.MOTOR_COMMAND, lambda m: _add(
                lock, motors, time.monotonic()), qos_profile(qos.COMMAND)),
            node.create_subscription(Float64MultiArray, final_topic, lambda m: _add(
                lock, finals, time.monotonic()), qos_profile(qos.COMMAND))]
        subs.append(node.create_subscription(Image, names.image_raw(cams[0]), lambda m: _add(
            lock, images, (time.monotonic(), stamp_to_ns(m.header.stamp))),
            qos_profile(qos.IMAGE)))
        for topic in pixel_topics:
            subs.append(node.create_subscription(PointStamped, topic, lambda m: _add(
                lock, pixels, (time.monotonic(), stamp_to_ns(m.header.stamp))),
                qos_profile(qos.STATE)))
        log(f'latency: graph up; {moves} target moves, {move_period_s:.0f} s apart')
        t0 = time.monotonic()
        for _ in range(moves):
            try:
                probe.call(names.SIM_RANDOM_TARGET, Trigger, timeout=10.0)
            except GraphTimeout:
                pass
            time.sleep(move_period_s)
        measured_s = time.monotonic() - t0
        for sub in subs:
            node.destroy_subscription(sub)
    with lock:
        lat = pair_latencies(clock, pixels, motors, finals)
        counts = {'clock': len(clock), f'{cams[0]} image_raw': len(images),
                  'target_px': len(pixels), 'motor_command': len(motors),
                  final_topic: len(finals)}
        image_lat = pair_latencies(clock, images, [], [])['target_px']
    sim_rtf = float('nan')
    if len(clock) > 1:
        c = np.array(sorted(clock))
        sim_rtf = float((c[-1, 1] - c[0, 1]) * 1e-9 / (c[-1, 0] - c[0, 0]))
    stages = {f'{cams[0]} image_raw (simulator)': percentiles_ms(image_lat),
              'target_px (detector)': percentiles_ms(lat['target_px']),
              'motor_command (sofm_controller)': percentiles_ms(lat['motor_command']),
              f'{final_topic} (cerebellar_corrector)':
                  percentiles_ms(lat['final_command'])}
    rates = ', '.join(f'{k} {v / measured_s:.1f} Hz' for k, v in counts.items())
    note = (f'{arm}, nodes: {", ".join(nodes)}; {measured_s:.0f} s measured; received by the '
            f'probe: {rates} (images best-effort: a probe may drop some); simulator real-time '
            f'factor {sim_rtf:.2f}. Latency from the '
            'image stamp (scene instant, so it includes rendering) to the probe receiving the '
            'message; commands paired by order (no stamps on Float64MultiArray).')
    return {'available': True, 'arm': arm, 'nodes': nodes, 'stages': stages, 'counts': counts,
            'sim_real_time_factor': sim_rtf, 'measured_s': measured_s, 'note': note}


def _add(lock: threading.Lock, where: list, item) -> None:
    with lock:
        where.append(item)
