"""The simulated graph as the launch script starts it, for the benchmarks that measure it.

`launched_graph` runs `launch/sim.sh ARM` (a fresh ROS domain it picks and announces) with an
extra parameter file, and always stops it: SIGINT (the script's trap stops every node), then
SIGKILL by pid for any node left after the grace period.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:     # rclpy is imported only by the benchmarks that start a graph
    from softarm_control.ros.graph_probe import GraphProbe

ROOT = Path(__file__).resolve().parents[2]
#: the nodes `launch/sim.sh ARM` starts
GRAPH = ['softarm_sim', 'target_detector', 'sofm_controller', 'cerebellar_corrector']


@contextmanager
def launched_graph(arm: str, params: Path, run_dir: Path, log_path: Path,
                   startup_timeout_s: float,
                   only: list[str] | None = None) -> Iterator[tuple[subprocess.Popen, int | None]]:
    """(the script's process, its ROS_DOMAIN_ID or None if it did not start); stopped on exit."""
    # the script claims a free ROS domain (and says which); ours must not leak into it
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    env['PYTHONUNBUFFERED'] = '1'
    cmd = ['bash', str(ROOT / 'launch' / 'sim.sh'), arm, '--params', str(params),
           '--run-dir', str(run_dir), '--timeout', str(int(startup_timeout_s))]
    if only:
        cmd += ['--only', *only]
    with open(log_path, 'wb') as fh:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=env, start_new_session=True)
    try:
        yield proc, _domain_of(proc, log_path, timeout_s=startup_timeout_s)
    finally:
        _stop(proc, log_path)


def wait_for_graph(probe: GraphProbe, proc: subprocess.Popen, log_path: Path,
                   topics: list[str], startup_timeout_s: float) -> str | None:
    """Until every topic in `topics` has a publisher in the probe's domain: None, or why not
    (the script stopped, or the bound passed), with the log's tail."""
    from softarm_control.ros.graph_probe import GraphTimeout
    deadline = time.monotonic() + startup_timeout_s
    while True:
        if proc.poll() is not None:
            return 'the graph stopped during start-up: ' + _tail(log_path)
        try:
            probe.wait_for_topics(topics, timeout=2.0)
            return None
        except GraphTimeout as exc:
            if time.monotonic() > deadline:
                return f'{exc} (graph log tail: {_tail(log_path)})'


def _tail(log_path: Path) -> str:
    return log_path.read_text(errors='replace')[-800:]


def not_started(log_path: Path) -> dict[str, object]:
    """The benchmarks' answer when the script did not come up: its log's tail."""
    return {'available': False,
            'reason': 'launch/sim.sh did not start: ' + _tail(log_path)}


def _stop(proc: subprocess.Popen, log_path: Path, grace_s: float = 20.0) -> None:
    """SIGINT the launch script (its trap stops the nodes); SIGKILL anything left by pid."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    # the script names each node's pid in its log ("started NAME (pid N)")
    for line in log_path.read_text(errors='replace').splitlines():
        if '(pid ' in line:
            try:
                pid = int(line.rsplit('(pid ', 1)[1].rstrip(')'))
                os.killpg(pid, signal.SIGKILL)
            except (ValueError, ProcessLookupError, PermissionError):
                pass


def _domain_of(proc: subprocess.Popen, log_path: Path, timeout_s: float) -> int | None:
    """The ROS_DOMAIN_ID the launch script announced in its log (None if it exited)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        for line in log_path.read_text(errors='replace').splitlines():
            if 'ROS_DOMAIN_ID=' in line:
                return int(line.split('ROS_DOMAIN_ID=', 1)[1].split()[0])
        time.sleep(0.2)
    return None
