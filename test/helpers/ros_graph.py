"""Real processes over real DDS, for integration tests.

`RosGraph` starts executables (node console scripts, `softarm ...`) as separate processes in
their own process groups, all in one isolated ROS_DOMAIN_ID, with a `GraphProbe` joined to
the same domain for the test to watch and poke the graph. `close()` (called by the fixture
whatever the test did) stops every process it started: SIGINT, then SIGKILL after a grace
period, and reports the log of any that had to be killed.
"""

from __future__ import annotations

import atexit
import os
import random
import shutil
import signal
import subprocess
import time
from pathlib import Path

from softarm_control.ros.graph_probe import GraphProbe, GraphTimeout

# Domain ids are claimed with the launch scripts' own lock (launch/lib.sh, sa_pick_domain): a
# directory /tmp/softarm-ros-domain-<id> holding the owner's pid, made with an atomic mkdir. So
# suites, demos and benchmarks running side by side on one machine never share a domain. A lock
# whose owner is gone is taken over; ours are removed when this process exits.
_LOCK_BASE = Path(os.environ.get('TMPDIR', '/tmp')) / 'softarm-ros-domain'
_claimed: list[Path] = []


def _claim(domain: int) -> bool:
    lock = Path(f'{_LOCK_BASE}-{domain}')
    try:
        lock.mkdir()
    except FileExistsError:
        try:
            owner = int((lock / 'pid').read_text())
            os.kill(owner, 0)
            return False                       # alive: someone else's
        except (OSError, ValueError):
            shutil.rmtree(lock, ignore_errors=True)   # stale (or half-made): take it over
            try:
                lock.mkdir()
            except FileExistsError:
                return False
    (lock / 'pid').write_text(str(os.getpid()))
    _claimed.append(lock)
    return True


@atexit.register
def release_domains() -> None:
    """Give back every domain this process claimed (after a test: its processes are gone)."""
    while _claimed:
        shutil.rmtree(_claimed.pop(), ignore_errors=True)


def next_domain_id() -> int:
    """A ROS domain id in 1..100 that no other suite, demo or benchmark on this host uses."""
    for _ in range(400):
        domain = random.randint(1, 100)
        if _claim(domain):
            return domain
    raise RuntimeError(f'no free ROS domain id in 1..100 (locks {_LOCK_BASE}-*)')


class RosGraph:
    """Processes of one test, in one ROS domain."""

    def __init__(self, log_dir: Path, domain_id: int | None = None) -> None:
        self.domain_id = next_domain_id() if domain_id is None else domain_id
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = {**os.environ, 'ROS_DOMAIN_ID': str(self.domain_id),
                    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
                    'MUJOCO_GL': os.environ.get('MUJOCO_GL', 'egl'),
                    'PYTHONUNBUFFERED': '1',
                    # a crash of a node prints its Python stack into the node's log
                    'PYTHONFAULTHANDLER': '1',
                    # nodes stop if the test process dies without cleaning up
                    'SOFTARM_EXIT_WITH_PARENT': '1'}
        self.procs: dict[str, subprocess.Popen] = {}
        self._probe: GraphProbe | None = None

    @property
    def probe(self) -> GraphProbe:
        if self._probe is None:
            self._probe = GraphProbe(self.domain_id)
        return self._probe

    def start(self, *cmd: str, name: str | None = None,
              env: dict[str, str] | None = None) -> subprocess.Popen:
        """Start `cmd` (its own process group), stdout+stderr to `<log_dir>/<name>.log`."""
        name = name or Path(cmd[0]).name
        if name in self.procs:
            raise ValueError(f'a process named {name!r} is already running')
        log = open(self.log_dir / f'{name}.log', 'wb')  # noqa: SIM115 - closed by the child
        proc = subprocess.Popen(list(cmd), stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env={**self.env, **(env or {})},
                                start_new_session=True)
        log.close()
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        path = self.log_dir / f'{name}.log'
        return path.read_text(errors='replace') if path.exists() else ''

    def logs(self) -> str:
        return '\n'.join(f'--- {n} ---\n{self.log(n)[-3000:]}' for n in self.procs)

    def wait_for_topics(self, topics, timeout: float = 30.0) -> None:
        """Like GraphProbe.wait_for_topics, but fails early (with logs) if a process died."""
        deadline = time.monotonic() + timeout
        while True:
            self.assert_alive()
            try:
                self.probe.wait_for_topics(topics, timeout=min(1.0, max(0.0, deadline - time.monotonic())))
                return
            except GraphTimeout as exc:
                if time.monotonic() > deadline:
                    raise GraphTimeout(f'{exc}\n{self.logs()}') from None

    def assert_alive(self) -> None:
        dead = {n: p.returncode for n, p in self.procs.items() if p.poll() is not None}
        if dead:
            raise AssertionError(f'process(es) exited early: {dead}\n{self.logs()}')

    def stop(self, name: str, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Send `sig` to the process group of `name`, wait; SIGKILL after `timeout`."""
        proc = self.procs.pop(name)
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                pass
            try:
                proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=5)
        return proc.returncode

    def close(self) -> None:
        for name in list(self.procs):
            self.stop(name)
        if self._probe is not None:
            self._probe.close()
            self._probe = None
