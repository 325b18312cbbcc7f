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


def _failed_lib_script(tmp_path, name: str, body: str) -> str:
    """What a script on launch/lib.sh with `body` printed (--timeout 2), once it failed
    (exit 1) and left no process."""
    from helpers.launch_script import ROOT, Script, script_env
    from helpers.ros_graph import next_domain_id
    script = tmp_path / f'{name}.sh'
    script.write_text(f'set -euo pipefail\nsource {ROOT}/launch/lib.sh\n'
                      f'sa_setup\nsa_parse_common "$@"\nsa_begin {name}\n' + body)
    run = Script(['bash', str(script), '--timeout', '2', '--run-dir', str(tmp_path / 'run')],
                 script_env(next_domain_id()))
    try:
        assert run.proc.wait(timeout=60) == 1, run.text
    finally:
        run.kill()
    assert not [p for p in run.pids().values() if _alive(p)], run.text
    return run.text


def test_a_live_node_whose_topics_stay_unseen_is_asked_for_again_then_named(tmp_path):
    """launch/lib.sh: a node that is alive but not seen publishing gets a second look by a new
    DDS participant (said, with the nodes the first one saw), then fails naming the topic."""
    text = _failed_lib_script(tmp_path, 'mute', 'sa_start mute sleep 60\n'
                              'sa_wait_topics mute never/published || exit 1\n')
    assert 'mute: not seen publishing never/published within 2 s; nodes seen: [' in text, text
    assert "FAILED: mute did not publish ['never/published'] within 2 s" in text, text


def test_a_group_wait_names_the_node_that_stays_unseen_and_the_one_that_died(tmp_path):
    """launch/lib.sh's sa_wait_nodes waits for every node's topics with one wait-topics; when
    that does not succeed it asks node by node, once each, and names the node: one alive but
    never publishing (said within the time of two looks), then one that died."""
    wait = 'sa_wait_nodes planar sofm_controller || exit 1\n'
    text = _failed_lib_script(tmp_path, 'group', 'sa_start sofm_controller sleep 60\n' + wait)
    assert "FAILED: sofm_controller did not publish ['motor_command'] within 2 s" in text, text
    assert 'not every node seen publishing within 2 s' in text, text
    assert 'asking again' not in text, text          # one look more, not two
    text = _failed_lib_script(tmp_path, 'group', 'sa_start sofm_controller sh -c "exit 7"\n'
                              + wait)
    assert 'FAILED: sofm_controller exited (code 7) before its topics came up' in text, text
