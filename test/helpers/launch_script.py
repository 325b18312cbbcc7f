"""A launch script (launch/*.sh) as a subprocess in its own session, for the graph tests."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


class Script:
    """A launch script as a subprocess; collects its stderr lines and the pids it started."""

    def __init__(self, args: list[str], env: dict[str, str]) -> None:
        self.lines: list[str] = []
        self.proc = subprocess.Popen(args, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True,
                                     start_new_session=True)
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line.rstrip('\n'))

    @property
    def text(self) -> str:
        return '\n'.join(self.lines)

    def pids(self) -> dict[str, int]:
        return {m[1]: int(m[2]) for m in re.finditer(r'started (\S+) \(pid (\d+)\)', self.text)}

    def wait_for_line(self, pattern: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while not re.search(pattern, self.text):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise AssertionError(f'no line matching {pattern!r}; output:\n{self.text}')
            time.sleep(0.1)

    def wait(self, timeout: float) -> int:
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            try:   # how the script stands with signals (blocked, ignored, caught)
                status = Path(f'/proc/{self.proc.pid}/status').read_text()
                sig = '\n'.join(line for line in status.splitlines() if line.startswith('Sig'))
            except OSError:
                sig = ''
            self.kill()
            raise AssertionError(f'script still running after {timeout} s:\n{self.text}\n{sig}')
        self._reader.join(timeout=5)
        return code

    def kill(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                # Said in the text, for the test that then finds processes left: the script,
                # not its nodes, did not stop (with what its process group was doing).
                self.lines.append(f'[test] the script did not exit within 20 s of SIGINT: SIGKILL; '
                                  f'its process group: {_group_states(self.proc.pid)}')
                os.killpg(self.proc.pid, signal.SIGKILL)
        for pid in self.pids().values():      # whatever the script failed to stop
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


def _group_states(pgid: int) -> str:
    """'pid comm state' of every process in group `pgid` (from /proc), for a failure text."""
    out = []
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            head, rest = stat.read_text().rsplit(')', 1)
        except OSError:
            continue
        fields = rest.split()
        if int(fields[2]) == pgid:
            out.append(f'{stat.parent.name} {head.split("(", 1)[1]} {fields[0]}')
    return '; '.join(sorted(out)) or 'none'


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:   # an unreaped zombie is not a running process
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def script_env(domain: int) -> dict[str, str]:
    return {**os.environ, 'ROS_DOMAIN_ID': str(domain), 'PYTHONUNBUFFERED': '1'}
