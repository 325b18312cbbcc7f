"""bag_replay on bad input: a clear one-line error naming the bag (and topic), exit 1."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

from helpers import bad_bags


def replay(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(['bag_replay', *args], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize('make, args, match', [
    (lambda tmp: tmp / 'nope', [], 'no such bag'),
    (bad_bags.truncated, [], 'cannot open bag'),
    (bad_bags.unknown_type, [], "topic 'odd': message type 'my_pkg/msg/Odd': no Python"),
    (lambda tmp: bad_bags.FIXTURE, ['--topics', 'nope'], r"--topics \['nope'\] not in the bag"),
    (lambda tmp: bad_bags.FIXTURE, ['--start-offset', '1000'], 'past the end'),
    (lambda tmp: bad_bags.FIXTURE, ['--remap', 'x=y'], 'FROM:=TO'),
])
def test_bad_input(tmp_path: Path, make, args, match):
    bag = make(tmp_path)
    proc = replay(str(bag), *args)
    assert proc.returncode == 1, proc.stderr
    assert '[bag_replay] error:' in proc.stderr and re.search(match, proc.stderr), proc.stderr
    assert 'Traceback' not in proc.stderr
    if 'FROM' not in match:
        assert str(bag) in proc.stderr
