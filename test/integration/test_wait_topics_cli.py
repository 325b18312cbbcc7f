"""`softarm wait-topics`: names and patterns against the published topics, and a dead pid."""

import argparse
import os
import subprocess
import sys

from softarm_control.cli.wait_topics import add_arguments, missing_topics
from softarm_core.process import alive as _alive


def test_names_and_patterns():
    published = {'/joint_states', '/camera/left/hand_px', '/camera/right/hand_px'}
    assert missing_topics(['joint_states', '/camera/*/hand_px'], published) == []
    assert missing_topics(['clock', 'camera/*/target_px', 'camera/left/hand_px'], published) \
        == ['clock', 'camera/*/target_px']


def test_a_zombie_counts_as_dead():
    child = subprocess.Popen([sys.executable, '-c', 'pass'])
    while True:                               # exited but not reaped: a zombie
        try:
            with open(f'/proc/{child.pid}/stat') as f:
                if f.read().rsplit(')', 1)[1].split()[0] == 'Z':
                    break
        except FileNotFoundError:
            break
    assert not _alive(child.pid)
    child.wait()
    assert not _alive(child.pid)
    assert _alive(os.getpid())


def test_arguments():
    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(['a', 'b', '--timeout', '5', '--pid', '1', '--pid', '2'])
    assert args.topics == ['a', 'b'] and args.timeout == 5.0 and args.pid == [1, 2]
