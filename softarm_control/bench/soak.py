"""Soak benchmark: babbling and reaching through the node graph for a long time.

    python -m softarm_control.bench.soak [--minutes 60] [--arm planar] [--babble-s 120]
                                         [--targets 10] [--run-dir DIR] [--json PATH]

Not a test (it runs for an hour). Starts `launch/sim.sh ARM` (simulator with cameras,
target_detector, sofm_controller, cerebellar_corrector, each its own process over DDS),
then cycles until the time is up: babble for `--babble-s` wall seconds
(`sofm_controller/set_babble`), then reach `--targets` random targets (`sim/random_target`,
a few seconds each, the map answering what the cameras see). Reports:

- every node's resident memory (VmRSS) when the graph is up, after the first cycle (the
  warm-up: the map and the caches are made then) and at the end; growth = end / warm-up - 1,
  which must stay at or under 10 %;
- the simulator's frames and dropped frames (its diagnostics), and the hand and target
  pixels the detector published (counted by a probe);
- babbling steps learned (the controller's log), restarts and deaths of nodes (none allowed:
  the launch script stops the graph when one dies, which ends the soak early).

Exit code 0 if no node died and every node's growth is at most 10 %, else 1.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from std_srvs.srv import SetBool, Trigger

from softarm_control.ros.graph_probe import GraphProbe, GraphTimeout
from softarm_control.ros.runtime import qos_profile
from softarm_msgs import names, qos

ROOT = Path(__file__).resolve().parents[2]
NODES = ('softarm_sim', 'target_detector', 'sofm_controller', 'cerebellar_corrector')
MAX_GROWTH = 0.10


def rss_kib(pid: int) -> int | None:
    """Resident set size of `pid` in KiB (None if it is gone)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


def node_pids(parent: int) -> dict[str, int]:
    """{executable name: pid} of the node processes the launch script `parent` started."""
    out: dict[str, int] = {}
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
            if int(fields[1]) != parent:
                continue
            pid = int(stat.parent.name)
            argv = (stat.parent / 'cmdline').read_bytes().split(b'\0')
        except (OSError, ValueError, IndexError):
            continue
        for arg in argv[:3]:
            name = Path(arg.decode(errors='replace')).name
            if name in NODES:
                out[name] = pid
    return out


@dataclass
class SoakReport:
    arm: str
    minutes_planned: float
    wall_s: float = 0.0               # from the start of the launch script
    soak_s: float = 0.0               # from graph up
    cycles: int = 0
    targets_reached_for: int = 0
    rss_kib_up: dict[str, int | None] = field(default_factory=dict)
    rss_kib_warm: dict[str, int | None] = field(default_factory=dict)
    rss_kib_end: dict[str, int | None] = field(default_factory=dict)
    growth: dict[str, float | None] = field(default_factory=dict)
    sim_frames: int | None = None
    sim_frames_dropped: int | None = None
    sim_real_time_factor: float | None = None
    pixels: dict[str, int] = field(default_factory=dict)
    babble_steps: int | None = None
    babble_updates: int | None = None
    restarts: int = 0
    deaths: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.deaths and not self.restarts and not self.errors and all(
            g is not None and g <= MAX_GROWTH for g in self.growth.values())


class Soak:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.run_dir = Path(args.run_dir or ROOT / 'runs' / time.strftime(
            'soak-%Y%m%dT%H%M%SZ', time.gmtime())).resolve()
        self.report = SoakReport(args.arm, args.minutes)
        self.proc: subprocess.Popen | None = None
        self.pids: dict[str, int] = {}
        self.counts: dict[str, int] = {}
        self.diag: dict[str, str] = {}

    def say(self, text: str) -> None:
        print(f'[soak {time.monotonic() - self.t0:7.0f} s] {text}', file=sys.stderr, flush=True)

    def start_graph(self) -> int:
        """Start launch/sim.sh; returns the ROS domain it picked once the graph is up."""
        self.run_dir.mkdir(parents=True, exist_ok=True)
        env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
        self.proc = subprocess.Popen(
            [str(ROOT / 'launch' / 'sim.sh'), self.args.arm, '--run-dir', str(self.run_dir)],
            stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env,
            start_new_session=True)
        domain = None
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            sys.stderr.write('  | ' + line)
            m = re.search(r'ROS_DOMAIN_ID=(\d+)', line)
            if m:
                domain = int(m.group(1))
            if 'graph up' in line:
                break
        # Keep draining the script's messages (a full pipe would block it) into its log.
        threading.Thread(target=self._drain, daemon=True).start()
        if domain is None or self.proc.poll() is not None:
            raise RuntimeError(f'launch/sim.sh did not bring the graph up (logs: {self.run_dir})')
        return domain

    def _drain(self) -> None:
        with open(self.run_dir / 'soak_sim.sh.log', 'a') as log:
            for line in self.proc.stderr:
                log.write(line)
                log.flush()

    def sample(self) -> dict[str, int | None]:
        return {n: rss_kib(pid) for n, pid in self.pids.items()}

    def check_alive(self) -> None:
        now = node_pids(self.proc.pid) if self.proc else {}
        for n, pid in self.pids.items():
            if now.get(n) != pid:
                if n in now:
                    self.report.restarts += 1
                if n not in self.report.deaths:
                    self.report.deaths.append(n)
        if self.report.deaths:
            raise RuntimeError(f'node(s) gone: {self.report.deaths} (logs: {self.run_dir})')

    def _count(self, key: str) -> None:
        self.counts[key] = self.counts.get(key, 0) + 1

    def _on_diag(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name == 'softarm_sim':
                self.diag = {kv.key: kv.value for kv in status.values}

    def run(self) -> SoakReport:
        self.t0 = time.monotonic()
        rep, args = self.report, self.args
        domain = self.start_graph()
        self.pids = node_pids(self.proc.pid)
        missing = sorted(set(NODES) - set(self.pids))
        if missing:
            raise RuntimeError(f'node processes not found under the launch script: {missing}')
        rep.rss_kib_up = self.sample()
        self.say(f'graph up on domain {domain}: pids {self.pids}; RSS KiB {rep.rss_kib_up}')
        self.up = time.monotonic()
        end = self.up + 60.0 * args.minutes              # from graph up
        with GraphProbe(domain_id=domain, name='soak_probe') as probe:
            node = probe.node
            subs = [node.create_subscription(DiagnosticArray, names.DIAGNOSTICS, self._on_diag,
                                             qos_profile(qos.DIAGNOSTICS))]
            from softarm_control.params.sofm_controller import load_controller_config
            for cam in load_controller_config(args.arm).cameras:
                for obj in ('hand', 'target'):
                    topic = names.pixel_point(cam, obj)
                    subs.append(node.create_subscription(
                        PointStamped, topic, lambda _m, t=topic: self._count(t),
                        qos_profile(qos.STATE)))
            while time.monotonic() < end:
                self.cycle(probe, end)
                rep.cycles += 1
                if rep.cycles == 1:
                    rep.rss_kib_warm = self.sample()
                    self.say(f'warm-up done; RSS KiB {rep.rss_kib_warm}')
                self.check_alive()
            rep.rss_kib_end = self.sample()
            rep.soak_s = time.monotonic() - self.up
            rep.pixels = dict(self.counts)
            for n in self.pids:
                warm, last = rep.rss_kib_warm.get(n), rep.rss_kib_end.get(n)
                rep.growth[n] = None if not warm or last is None else last / warm - 1.0
            if self.diag:
                rep.sim_frames = int(self.diag.get('frames', 0))
                rep.sim_frames_dropped = int(self.diag.get('frames_dropped', 0))
                rep.sim_real_time_factor = float(self.diag.get('real_time_factor', 'nan'))
            for s in subs:
                node.destroy_subscription(s)
        return rep

    def cycle(self, probe: GraphProbe, end: float) -> None:
        args = self.args
        reply = probe.call(names.SOFM_SET_BABBLE, SetBool, SetBool.Request(data=True), timeout=30)
        if not reply.success:
            raise RuntimeError(f'set_babble refused: {reply.message}')
        stop = min(end, time.monotonic() + args.babble_s)
        while time.monotonic() < stop:
            time.sleep(1.0)
            self.check_alive()
        probe.call(names.SOFM_SET_BABBLE, SetBool, SetBool.Request(data=False), timeout=30)
        for _ in range(args.targets):
            if time.monotonic() >= end:
                break
            placed = probe.call(names.SIM_RANDOM_TARGET, Trigger, timeout=30)
            if not placed.success:
                self.report.errors.append(f'random_target: {placed.message}')
            time.sleep(args.reach_s)
            self.report.targets_reached_for += 1
        self.read_progress()
        self.say(f'cycle {self.report.cycles + 1}: {self.report.babble_steps} babbling steps, '
                 f'{self.report.targets_reached_for} targets; RSS KiB {self.sample()}')

    def read_progress(self) -> None:
        log = self.run_dir / 'sofm_controller.log'
        try:
            found = re.findall(r'babbling: (\d+) steps, (\d+) updates', log.read_text())
        except OSError:
            return
        if found:
            self.report.babble_steps, self.report.babble_updates = (int(x) for x in found[-1])

    def stop(self) -> None:
        if self.proc is None or self.proc.poll() is not None:
            return
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


def report_text(rep: SoakReport) -> str:
    def mib(v: int | None) -> str:
        return '-' if v is None else f'{v / 1024:.1f}'
    lines = [f'soak {rep.arm}: {rep.soak_s / 60:.1f} min from graph up ({rep.minutes_planned:g} '
             f'planned; {rep.wall_s / 60:.1f} min with start-up and stop), '
             f'{rep.cycles} cycles, {rep.babble_steps} babbling steps ({rep.babble_updates} '
             f'updates), {rep.targets_reached_for} targets reached for',
             'node                   RSS MiB: up    warm    end   growth (end / warm - 1)']
    for n in rep.rss_kib_up:
        g = rep.growth.get(n)
        lines.append(f'{n:22s} {mib(rep.rss_kib_up[n]):>10s} {mib(rep.rss_kib_warm.get(n)):>7s} '
                     f'{mib(rep.rss_kib_end.get(n)):>6s}   '
                     f'{"-" if g is None else f"{100 * g:+.1f} %"}')
    lines.append(f'simulator: {rep.sim_frames} frames, {rep.sim_frames_dropped} dropped, '
                 f'real-time factor {rep.sim_real_time_factor}')
    lines.append('detector pixels received: ' + ', '.join(
        f'{t} {n}' for t, n in sorted(rep.pixels.items())))
    lines.append(f'restarts {rep.restarts}; nodes died: {rep.deaths or "none"}')
    lines += [f'error: {e}' for e in rep.errors]
    lines.append(f'verdict: {"PASS" if rep.ok else "FAIL"} (growth <= {100 * MAX_GROWTH:.0f} %, '
                 'no restarts, no deaths)')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--minutes', type=float, default=60.0)
    parser.add_argument('--arm', default='planar', choices=['planar', 'limb3d', 'softarm'])
    parser.add_argument('--babble-s', type=float, default=120.0,
                        help='wall s of babbling per cycle (default 120)')
    parser.add_argument('--targets', type=int, default=10, help='targets per cycle (default 10)')
    parser.add_argument('--reach-s', type=float, default=3.0, help='wall s per target')
    parser.add_argument('--run-dir', help='logs (default runs/soak-<timestamp>)')
    parser.add_argument('--json', help='also write the report here')
    args = parser.parse_args(argv)
    if args.minutes <= 0 or args.babble_s <= 0 or args.targets < 0 or args.reach_s <= 0:
        parser.error('--minutes, --babble-s, --reach-s must be > 0 and --targets >= 0')
    soak = Soak(args)
    try:
        soak.run()
    except (RuntimeError, GraphTimeout) as exc:
        soak.report.errors.append(str(exc))
    except KeyboardInterrupt:
        soak.report.errors.append('interrupted (Ctrl-C)')
    finally:
        soak.report.wall_s = time.monotonic() - soak.t0
        soak.read_progress()
        soak.stop()
    print(report_text(soak.report))
    print(f'logs: {soak.run_dir}')
    if args.json:
        from softarm_core import atomic_write
        atomic_write.write_text(args.json, json.dumps(asdict(soak.report), indent=2) + '\n')
    return 0 if soak.report.ok else 1


if __name__ == '__main__':
    sys.exit(main())
