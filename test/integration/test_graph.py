"""The whole graph as users run it: launch/sim.sh and launch/demo.sh, real processes over DDS.

- demo.sh on `planar` and `softarm` with small sizes (SIZES: 300 and 200 babbling steps, 3
  and 2 targets, at most 20 and 12 practice movements each; 320x240 frames) at its default
  pace (speed_factor 0: lock-step cameras, babbling on the camera trigger) and the cameras in
  the loop: every topic
  of the contract flows (watched by a probe in the script's ROS domain), the corrector's
  practice reports flow while it practises and every practised target ends with an outcome
  report, reach error with the trained map beats the untrained map and the cerebellar stage
  lowers it further, and when the script ends no process it started is left.
- sim.sh: a node killed from outside makes it stop the others and name the dead one and its
  log; SIGINT leaves no process.
"""

from __future__ import annotations

import json
import os
import re
import signal
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import Float64MultiArray

from helpers.launch_script import Script, alive, script_env
from helpers.ros_graph import next_domain_id
from helpers.small_params import small_params
from softarm_control.ros.graph_probe import GraphProbe
from softarm_control.ros.runtime import qos_profile
from softarm_msgs import names, qos

pytestmark = pytest.mark.integration

CAMERAS = {'planar': ['overhead'], 'softarm': ['left', 'right']}
# (babbling steps, targets, practice movements per target at most): the SoftArm's rendering
# of two cameras and its practice were over half of the suite's largest test
SIZES = {'planar': (300, 3, 20), 'softarm': (200, 2, 12)}


def _flowing_topics(arm: str) -> dict[str, tuple[type, object]]:
    final = names.command_topic(arm)
    topics = {names.JOINT_STATES: (JointState, qos.STATE), names.CLOCK: (Clock, qos.CLOCK),
              names.sim_point('hand'): (PointStamped, qos.STATE),
              names.MOTOR_COMMAND: (Float64MultiArray, qos.COMMAND),
              final: (Float64MultiArray, qos.COMMAND)}
    for cam in CAMERAS[arm]:
        topics[names.image_raw(cam)] = (Image, qos.IMAGE)
        topics[names.pixel_point(cam, 'hand')] = (PointStamped, qos.STATE)
    return topics


@pytest.mark.parametrize('arm', [pytest.param('planar', marks=pytest.mark.heavy(75)),
                                 pytest.param('softarm', marks=pytest.mark.heavy(100))])
def test_demo_over_the_graph_learns_and_leaves_nothing(arm, tmp_path, script_cleanup):
    steps, targets, iterations = SIZES[arm]
    small = tmp_path / 'small.yaml'
    small.write_text(small_params(iterations))
    domain = next_domain_id()
    run_dir = tmp_path / 'run'
    demo = Script(['launch/demo.sh', '--arm', arm, '--steps', str(steps), '--targets',
                   str(targets), '--seed', '3', '--params', str(small),
                   '--run-dir', str(run_dir)], script_env(domain))
    script_cleanup.append(demo)
    demo.wait_for_line(r'started experiment', timeout=120)
    # Every topic flows while the experiment runs (babbling: commands, frames, detections).
    with GraphProbe(domain) as probe:
        # The practice reports are subscribed to now, long before they come: subscribed at
        # 'phase practice', discovery under load matched after a 30 s practice had ended.
        practice_reports: list[DiagnosticStatus] = []
        probe.node.create_subscription(DiagnosticStatus, names.CEREBELLAR_PRACTICE,
                                       practice_reports.append, qos_profile(qos.EVENTS))
        demo.wait_for_line(r'phase babble', timeout=120)
        probe.wait_for_messages(_flowing_topics(arm), timeout=60)
        # Bounds, not timings: generous for a loaded 2-core machine (the softarm's 3 practised
        # targets took 160 s of 240 for two of them under a load of 9).
        code = demo.wait(timeout=1080)
        assert practice_reports, 'no practice report on the topic while the corrector practised'

    assert code == 0, demo.text
    pids = demo.pids()
    assert set(pids) >= {'softarm_sim', 'target_detector', 'sofm_controller',
                         'cerebellar_corrector', 'experiment'}
    assert not [n for n, p in pids.items() if alive(p)], 'processes left after demo.sh'

    results = json.loads((run_dir / 'results.json').read_text())
    s = results['summary']
    table = (run_dir / 'results.md').read_text()
    practice = '\n'.join(line for line in (run_dir / 'cerebellar_corrector.log').read_text()
                         .splitlines() if 'task' in line)
    assert s['untrained']['scored_targets'] == s['basic']['scored_targets'] == targets, table
    # every practice ended with the corrector's outcome report (none fell silent)
    assert not [n for n in results['notes'] if 'practice of target' in n], results['notes']
    assert all(t['practice_success'] is not None for t in results['targets']), results['targets']
    assert s['basic']['mean_error_pct'] < s['untrained']['mean_error_pct'], table
    # The corrected stage ran through the map's own reach reports: every target reached with
    # visually guided corrections (a report each, corrections made), and scored.
    assert s['corrected']['scored_targets'] == targets, table
    assert not [n for n in results['notes'] if 'corrected reach of' in n], results['notes']
    reports = re.findall(r'reach \d+ done after (\d+) correction',
                         (run_dir / 'sofm_controller.log').read_text())
    assert len(reports) >= targets and any(int(k) > 0 for k in reports), reports
    assert s['cerebellar']['mean_error_pct'] < s['basic']['mean_error_pct'], \
        f'{table}\ncorrector:\n{practice}'
    for name in ('results.md', 'map.npz', 'lattice.png', 'errors.png', 'learning_curve.png'):
        assert (run_dir / name).is_file(), name
    # One workspace row per babbling step, with the pixels of its own view: the experiment
    # pairs the controller's step reports with what it saw at their stamps (a report may
    # come before those pixels do; babbling ahead, the next command comes before both).
    rows = [line.split(',') for line in
            (run_dir / 'babble_workspace.csv').read_text().splitlines()]
    assert [int(r[0]) for r in rows] == list(range(steps)), rows[:3]
    updates = int(re.findall(r'babbling: \d+ steps, (\d+) updates',
                             (run_dir / 'sofm_controller.log').read_text())[-1])
    with_pixels = sum(len(r) > 4 for r in rows)
    assert with_pixels >= 0.9 * updates > 0, (with_pixels, updates)
    # the default pace: lock-step, babbling on the camera trigger
    assert '(lock-step)' in (run_dir / 'softarm_sim.log').read_text()
    assert 'triggered: the simulator counts them' in \
        (run_dir / 'sofm_controller.log').read_text()


def _start_sim(tmp_path: Path, nodes: list[str]) -> Script:
    return Script(['launch/sim.sh', 'planar', '--only', *nodes, '--grace', '5',
                   '--run-dir', str(tmp_path / 'run')], script_env(next_domain_id()))


def test_sim_sh_stops_everything_when_a_node_dies(tmp_path, script_cleanup):
    sim = _start_sim(tmp_path, ['softarm_sim', 'target_detector'])
    script_cleanup.append(sim)
    sim.wait_for_line('graph up', timeout=90)
    pids = sim.pids()
    os.kill(pids['target_detector'], signal.SIGKILL)
    code = sim.wait(timeout=30)
    assert code == 1, sim.text
    log = tmp_path / 'run' / 'target_detector.log'
    assert f'FAILED: target_detector exited with code 137 (pid {pids["target_detector"]}); ' \
           f'its log: {log}' in sim.text
    assert not alive(pids['softarm_sim']), 'sim.sh left the simulator running'


def test_sigint_to_sim_sh_leaves_no_process(tmp_path, script_cleanup):
    sim = _start_sim(tmp_path, ['softarm_sim', 'target_detector'])
    script_cleanup.append(sim)
    sim.wait_for_line('graph up', timeout=90)
    pids = sim.pids()
    sim.proc.send_signal(signal.SIGINT)         # the script only, as a terminal's Ctrl-C would
    code = sim.wait(timeout=30)
    assert code == 130, sim.text
    assert 'got SIGINT: stopping' in sim.text
    assert not [n for n, p in pids.items() if alive(p)]
    assert 'SIGKILL' not in sim.text, 'a node needed SIGKILL: it ignores SIGINT'
