"""Benchmark of the detector: ms per 640x480 frame, and the node's latency over real DDS.

    python -m softarm_control.bench.detector [--poses 12] [--repeat 20] [--latency-frames 150]

1. Detection time: frames rendered by the simulator (`softarm`, both cameras, poses across
   the workspace; three markers each), every centroid method and candidate downscale,
   timed side by side in one run (median and p95 ms per frame).
2. End-to-end latency of the `target_detector` node as a real process: the benchmark
   publishes the rendered frames (and camera_info, pose) on two cameras at `--rate` Hz,
   each stamped with the wall clock at publication, and receives `camera/<cam>/hand_px` and
   `visual/hand`; latency = receipt - image stamp (p50, p99), plus how many arrived. Run
   twice, each in its own process: with Fast DDS's default transports, and with
   `config/fastdds.xml` (large shared-memory segment for 640x480 frames).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from softarm_control.vision.detector import DetectorConfig, MarkerDetector
from softarm_core.paths import arm_config, config_dir

ARM = 'softarm'


def render_frames(poses: int, seed: int = 3) -> tuple[list[np.ndarray], dict]:
    """(frames, cameras): `poses` settled random postures x every camera of the arm."""
    from softarm_sim.arms import make_arm
    arm = make_arm(ARM)
    rng = np.random.default_rng(seed)
    frames = []
    try:
        for i in range(poses):
            arm.apply_motor(rng.uniform(0.0, 1.0, arm.n_motors))
            arm.settle()
            for name in arm.camera_names:
                frames.append(arm.render(name))
            print(f'\rrendering poses {i + 1}/{poses}', end='', file=sys.stderr, flush=True)
        cams = {n: arm.camera(n) for n in arm.camera_names}
    finally:
        arm.close()
    print(file=sys.stderr)
    return frames, cams


def time_detection(frames: list[np.ndarray], repeat: int) -> list[dict]:
    """Wall and CPU (this thread) ms per frame of each variant, interleaved frame by frame so
    that the load of a shared machine hits every variant alike. CPU time is the fairer
    figure when other processes compete for the cores; wall time is what a node sees."""
    import cv2
    default_threads = cv2.getNumThreads()
    variants = [('ellipse', 2, 1), ('ellipse', 2, default_threads), ('ellipse', 1, 1),
                ('moments', 2, 1), ('moments', 1, 1)]
    wall: dict[tuple, list[float]] = {v: [] for v in variants}
    cpu: dict[tuple, list[float]] = {v: [] for v in variants}
    found: dict[tuple, int] = {v: 0 for v in variants}
    detectors = {v: MarkerDetector(DetectorConfig(centroid=v[0], downscale=v[1])) for v in variants}
    try:
        for r in range(repeat):
            for frame in frames:
                for v in variants:
                    cv2.setNumThreads(v[2])
                    t0, c0 = time.perf_counter(), time.thread_time()
                    out = detectors[v].detect(frame)
                    cpu[v].append((time.thread_time() - c0) * 1e3)
                    wall[v].append((time.perf_counter() - t0) * 1e3)
                    if r == 0:
                        found[v] += sum(d is not None for d in out.values())
    finally:
        cv2.setNumThreads(default_threads)
    return [{'centroid': v[0], 'downscale': v[1], 'opencv_threads': v[2],
             'median_ms': float(np.median(wall[v])), 'p95_ms': float(np.percentile(wall[v], 95)),
             'cpu_median_ms': float(np.median(cpu[v])),
             'markers_per_frame': found[v] / len(frames), '_cpu_ms': cpu[v]} for v in variants]


# --- latency (a worker process per transport) ----------------------------------------------

def latency_worker(frames_file: str, n_frames: int, rate_hz: float, domain: int) -> dict:
    """Runs in its own process (its DDS participant gets that process's transport profile)."""
    from geometry_msgs.msg import PointStamped, PoseStamped
    from sensor_msgs.msg import CameraInfo, Image

    from softarm_control.ros.graph_probe import GraphProbe
    from softarm_msgs import convert, names, qos

    data = np.load(frames_file)
    frames, cams = data['frames'], [str(c) for c in data['cameras']]
    env = {**os.environ, 'ROS_DOMAIN_ID': str(domain), 'PYTHONUNBUFFERED': '1'}
    log = tempfile.NamedTemporaryFile('w+b', prefix='bench_target_detector_', suffix='.log', delete=False)
    node = subprocess.Popen(['target_detector', '--ros-args', '--params-file', str(arm_config(ARM))],
                            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    probe = GraphProbe(domain, name='bench_detector_probe')
    received: dict[str, list[tuple[int, int]]] = {c: [] for c in cams}
    world: list[tuple[int, int]] = []
    try:
        def on_px(cam: str):
            return lambda m: received[cam].append((time.time_ns(), convert.stamp_to_ns(m.header.stamp)))
        from softarm_control.ros.runtime import qos_profile
        for cam in cams:
            probe.node.create_subscription(PointStamped, names.pixel_point(cam, 'hand'), on_px(cam),
                                           qos_profile(qos.STATE))
        probe.node.create_subscription(PointStamped, names.visual_point('hand'),
                                       lambda m: world.append((time.time_ns(), convert.stamp_to_ns(m.header.stamp))),
                                       qos_profile(qos.STATE))
        img_pubs = {c: probe.publisher(names.image_raw(c), Image, qos.IMAGE) for c in cams}
        info_pubs = {c: probe.publisher(names.camera_info(c), CameraInfo, qos.IMAGE) for c in cams}
        for i, c in enumerate(cams):
            probe.publisher(names.camera_pose(c), PoseStamped, qos.LATCHED).publish(
                convert.pose_to_msg(data['positions'][i], data['rotations'][i], 0))
        for c in cams:
            probe.wait_for_subscribers(names.image_raw(c), timeout=30)
        time.sleep(1.0)  # discovery both ways (the node's publishers to our subscriptions)
        h, w = frames.shape[1:3]
        period = 1.0 / rate_hz
        next_t = time.monotonic()
        sent = 0
        for k in range(n_frames):
            stamp = time.time_ns()
            for i, c in enumerate(cams):
                frame = frames[(k * len(cams) + i) % len(frames)]
                info_pubs[c].publish(convert.camera_info_to_msg(data['k'][i], w, h, stamp, names.optical_frame(c)))
                img_pubs[c].publish(convert.image_to_msg(frame, stamp, names.optical_frame(c)))
            sent += 1
            next_t += period
            time.sleep(max(0.0, next_t - time.monotonic()))
        time.sleep(1.0)
    finally:
        probe.close()
        if node.poll() is None:
            os.killpg(node.pid, signal.SIGINT)
            try:
                node.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(node.pid, signal.SIGKILL)
                node.wait(timeout=5)
        log.close()
    lat = np.array([(r - s) / 1e6 for c in cams for r, s in received[c]])
    wlat = np.array([(r - s) / 1e6 for r, s in world])
    out = {'frames_sent_per_camera': sent,
           'px_received': {c: len(received[c]) for c in cams}, 'world_received': len(world),
           'node_log': log.name, 'px_latencies_ms': lat.round(3).tolist()}
    if lat.size:
        out.update(px_p50_ms=float(np.percentile(lat, 50)), px_p99_ms=float(np.percentile(lat, 99)))
    if wlat.size:
        out.update(world_p50_ms=float(np.percentile(wlat, 50)), world_p99_ms=float(np.percentile(wlat, 99)))
    return out


def run_latency(frames: list[np.ndarray], cams: dict, n_frames: int, rate_hz: float) -> dict:
    with tempfile.TemporaryDirectory(prefix='bench_detector_') as tmp:
        path = Path(tmp) / 'frames.npz'
        names_ = list(cams)
        np.savez(path, frames=np.array(frames), cameras=np.array(names_),
                 k=np.array([cams[n].k for n in names_]),
                 positions=np.array([cams[n].position for n in names_]),
                 rotations=np.array([cams[n].rotation for n in names_]))
        results = {}
        profile = str(config_dir() / 'fastdds.xml')
        for i, (label, extra) in enumerate([('default transports', {}),
                                            ('config/fastdds.xml', {'FASTDDS_DEFAULT_PROFILES_FILE': profile})]):
            env = {k: v for k, v in os.environ.items() if k != 'FASTDDS_DEFAULT_PROFILES_FILE'}
            env.update(extra)
            domain = 150 + (os.getpid() + i) % 50
            print(f'latency over DDS, {label} ...', file=sys.stderr, flush=True)
            proc = subprocess.run([sys.executable, '-m', 'softarm_control.bench.detector', '--latency-worker',
                                   str(path), '--latency-frames', str(n_frames), '--rate', str(rate_hz),
                                   '--domain', str(domain)], env=env, capture_output=True, text=True,
                                  timeout=120 + 2 * n_frames / rate_hz)
            if proc.returncode != 0:
                results[label] = {'error': proc.stderr.strip()[-2000:]}
                continue
            results[label] = json.loads(proc.stdout.strip().splitlines()[-1])
        return results


def plot(path: Path, rows: list[dict], latency: dict) -> Path:
    from softarm_control.experiment.plots import _save, plt
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    labels = [f'{r["centroid"]}\nds {r["downscale"]}, {r["opencv_threads"]} thr' for r in rows]
    a.boxplot([r['_cpu_ms'] for r in rows], showfliers=False)
    a.set_xticks(range(1, len(rows) + 1), labels, fontsize=8)
    a.axhline(5.0, color='#d62728', ls='--', lw=1, label='goal 5 ms')
    a.set_ylabel('CPU ms per 640x480 frame (3 markers)')
    a.set_title('detection cost')
    a.legend()
    for label, r in latency.items():
        lat = np.sort(np.asarray(r.get('px_latencies_ms', [])))
        if lat.size:
            b.plot(lat, np.arange(1, lat.size + 1) / r['frames_sent_per_camera'] / len(r['px_received']),
                   label=f'{label} ({lat.size} px received)')
    b.set_xscale('log')
    b.set_xlabel('image stamp -> pixel point received, ms')
    b.set_ylabel('share of frames sent')
    b.set_title('target_detector over DDS')
    b.legend(fontsize=8)
    return _save(fig, path)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m softarm_control.bench.detector',
                                     description=__doc__.splitlines()[0])
    parser.add_argument('--poses', type=int, default=12, help='rendered poses (x2 cameras)')
    parser.add_argument('--repeat', type=int, default=20, help='timed passes over the frames')
    parser.add_argument('--latency-frames', type=int, default=150, help='frames per camera over DDS')
    parser.add_argument('--rate', type=float, default=10.0, help='frames per second per camera')
    parser.add_argument('--skip-latency', action='store_true')
    parser.add_argument('--json', help='write the figures here')
    parser.add_argument('--plot', help='PNG: CPU ms per frame per variant, latency CDFs')
    parser.add_argument('--latency-worker', metavar='FRAMES_NPZ', help=argparse.SUPPRESS)
    parser.add_argument('--domain', type=int, default=150, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.latency_worker:
        print(json.dumps(latency_worker(args.latency_worker, args.latency_frames, args.rate, args.domain)))
        return 0
    import cv2
    frames, cams = render_frames(args.poses)
    h, w = frames[0].shape[:2]
    print(f'detection: {len(frames)} frames {w}x{h} from {ARM} ({len(cams)} cameras), '
          f'{args.repeat} passes, OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads')
    rows = time_detection(frames, args.repeat)
    print(f'{"centroid":<10}{"downscale":>10}{"threads":>8}{"wall median ms":>16}{"wall p95 ms":>13}'
          f'{"cpu median ms":>15}{"markers/frame":>15}')
    for r in rows:
        print(f'{r["centroid"]:<10}{r["downscale"]:>10}{r["opencv_threads"]:>8}{r["median_ms"]:>16.2f}'
              f'{r["p95_ms"]:>13.2f}{r["cpu_median_ms"]:>15.2f}{r["markers_per_frame"]:>15.2f}')
    print(f'(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores during the run)')
    result = {'detection': [{k: v for k, v in r.items() if not k.startswith('_')} for r in rows]}
    if not args.skip_latency:
        lat = run_latency(frames, cams, args.latency_frames, args.rate)
        result['latency'] = lat
        print(f'\nnode latency (image stamp -> receipt of the output), {args.latency_frames} frames '
              f'per camera at {args.rate:g} Hz, {w}x{h} rgb8:')
        for label, r in lat.items():
            if 'error' in r:
                print(f'  {label}: failed: {r["error"]}')
                continue
            got = ', '.join(f'{c} {n}' for c, n in r['px_received'].items())
            px = f'px p50 {r["px_p50_ms"]:.1f} ms, p99 {r["px_p99_ms"]:.1f} ms' if 'px_p50_ms' in r else 'no px'
            wd = f'visual p50 {r["world_p50_ms"]:.1f} ms, p99 {r["world_p99_ms"]:.1f} ms' \
                if 'world_p50_ms' in r else 'no visual'
            print(f'  {label:<20} {px}; {wd}; received hand_px {got}, visual {r["world_received"]} '
                  f'of {r["frames_sent_per_camera"]} frames')
    if args.plot:
        print(f'plot: {plot(Path(args.plot), rows, result.get("latency", {}))}')
    for r in result.get('latency', {}).values():
        r.pop('px_latencies_ms', None)
    if args.json:
        tmp = Path(args.json).with_suffix('.tmp')
        tmp.write_text(json.dumps(result, indent=2))
        tmp.replace(args.json)
    return 0


if __name__ == '__main__':
    sys.exit(main())
