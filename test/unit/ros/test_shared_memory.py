"""Stale Fast DDS shared-memory files are removed; a live participant's are never touched,
nor those of one still starting."""

import fcntl
import os
import subprocess
import sys
from pathlib import Path

from softarm_control.cli.main import main as softarm
from softarm_control.ros.shared_memory import StaleFiles, remove_stale

LIVE_SEGMENT, DEAD_SEGMENT = 'fastdds_0123456789abcdef', 'fastdds_fedcba9876543210'


def _aged(path: Path, seconds: float = 60.0) -> None:
    """Made `seconds` ago: what a dead owner's lock is by the time a clean runs."""
    then = path.stat().st_mtime - seconds
    os.utime(path, (then, then))


def _segment(d: Path, name: str, size: int = 8192) -> None:
    (d / name).write_bytes(b'\1' * size)
    (d / f'{name}_el').touch()
    _aged(d / f'{name}_el')


def _port(d: Path, number: int) -> str:
    name = f'fastdds_port{number}'
    (d / name).write_bytes(b'\1' * 4096)
    (d / f'{name}_sl').touch()
    _aged(d / f'{name}_sl')
    (d / f'sem.{name}_mutex').touch()
    return name


def test_only_files_whose_lock_nobody_holds_are_removed(tmp_path):
    _segment(tmp_path, LIVE_SEGMENT)
    _segment(tmp_path, DEAD_SEGMENT, size=3 * 4096)
    live_port = _port(tmp_path, 7411)
    _port(tmp_path, 7413)                                   # its owner is dead
    (tmp_path / 'lttng-ust-wait-6').touch()                 # not Fast DDS's: untouched
    (tmp_path / 'fastdds_0123_el').touch()                  # not a Fast DDS name: untouched
    _aged(tmp_path / 'fastdds_0123_el')
    # the live owner: another process holding both locks as Fast DDS does
    holder = subprocess.Popen([sys.executable, '-c', (
        'import fcntl, sys\n'
        f'a = open({str(tmp_path / (LIVE_SEGMENT + "_el"))!r}, "rb")\n'
        f'b = open({str(tmp_path / (live_port + "_sl"))!r}, "rb")\n'
        'fcntl.flock(a, fcntl.LOCK_EX); fcntl.flock(b, fcntl.LOCK_SH)\n'
        'print("held", flush=True); sys.stdin.read()\n')],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == 'held'
        found = remove_stale(tmp_path)
    finally:
        holder.communicate(timeout=10)
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted([LIVE_SEGMENT, f'{LIVE_SEGMENT}_el', live_port, f'{live_port}_sl',
                           f'sem.{live_port}_mutex', 'lttng-ust-wait-6', 'fastdds_0123_el'])
    assert found.removed == 5 and found.in_use == 2
    assert found.bytes >= 3 * 4096 + 4096       # the segment's and the port's pages at least
    # once the holder has exited, its files are stale too
    assert remove_stale(tmp_path).removed == 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ['fastdds_0123_el', 'lttng-ust-wait-6']


def test_a_lock_held_in_this_process_counts_as_live(tmp_path):
    _segment(tmp_path, LIVE_SEGMENT)
    with open(tmp_path / f'{LIVE_SEGMENT}_el', 'rb') as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        assert remove_stale(tmp_path) == StaleFiles(removed=0, bytes=0, in_use=1)
    assert (tmp_path / LIVE_SEGMENT).exists()


def test_a_lock_just_made_and_not_yet_taken_is_left_to_its_participant(tmp_path):
    """Fast DDS opens (creates) a lock file, then flocks it: in between, an unheld lock
    file seconds old is a participant starting, not a dead one."""
    _segment(tmp_path, LIVE_SEGMENT)
    os.utime(tmp_path / f'{LIVE_SEGMENT}_el')              # made just now
    assert remove_stale(tmp_path) == StaleFiles(removed=0, bytes=0, in_use=1)
    assert (tmp_path / LIVE_SEGMENT).exists() and (tmp_path / f'{LIVE_SEGMENT}_el').exists()
    # the same file, unheld long after: its owner is dead
    assert remove_stale(tmp_path, min_age_s=0.0).removed == 2


def test_a_missing_directory_holds_nothing_stale(tmp_path):
    assert remove_stale(tmp_path / 'none') == StaleFiles(0, 0, 0)


def test_the_command_says_what_it_removed_and_is_quiet_when_nothing_was(tmp_path, capsys):
    _segment(tmp_path, DEAD_SEGMENT)
    assert softarm(['shm-clean', '--dir', str(tmp_path), '--quiet']) == 0
    assert 'removed 2 stale Fast DDS file(s)' in capsys.readouterr().out
    assert softarm(['shm-clean', '--dir', str(tmp_path), '--quiet']) == 0
    assert capsys.readouterr().out == ''
