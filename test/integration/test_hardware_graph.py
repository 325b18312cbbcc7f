"""The hardware path as users run it, with the emulated drive and emulated cameras.

- `launch/hardware.sh --emulate`: the whole graph comes up with no simulator: the cameras
  render the emulator's arm, the detector finds the hand in them, the corrector advertises
  pressure_command,
  the calibrated cameras (config/emulated, `softarm calibrate --emulate`) triangulate the hand
  where the emulator's ground truth has it,
- `launch/demo.sh --hardware --emulate` small: the paper's experiment on the hardware path,
  scored by the cameras, with the emulator's ground truth beside, and no `sim/*` topic or /clock exists.
"""

from __future__ import annotations

import json
import time

import mujoco
import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import Image, JointState

from helpers.launch_script import Script, alive, script_env
from helpers.ros_graph import next_domain_id
from softarm_control.ros.graph_probe import GraphProbe
from softarm_control.ros.runtime import qos_profile
from softarm_msgs import convert, names, qos
from softarm_sim.arms import model_path
from softarm_sim.emulated_camera import read_scene, scene_markers

pytestmark = pytest.mark.integration

CAMERAS = ('left', 'right')


@pytest.mark.heavy(40)
def test_hardware_sh_emulate_runs_the_whole_graph_without_a_simulator(tmp_path, script_cleanup):
    domain = next_domain_id()
    scene = tmp_path / 'run' / 'scene'
    hw = Script(['launch/hardware.sh', '--emulate', '--run-dir', str(tmp_path / 'run')],
                script_env(domain))
    script_cleanup.append(hw)
    hw.wait_for_line(r'graph up', timeout=120)
    topics = {names.JOINT_STATES: (JointState, qos.STATE)}
    for cam in CAMERAS:
        topics[names.image_raw(cam)] = (Image, qos.IMAGE)
        topics[names.pixel_point(cam, 'hand')] = (PointStamped, qos.STATE)
    with GraphProbe(domain) as probe:
        # Subscribed first, long before the points are awaited: a subscription made late
        # must not be what decides whether they come in time.
        seen, pixels = [], {cam: 0 for cam in CAMERAS}
        probe.node.create_subscription(
            PointStamped, names.visual_point('hand'),
            lambda m: seen.append((convert.point_from_msg(m)[0], read_scene(scene))), qos_profile(qos.STATE))
        probe.wait_for_messages(topics, timeout=60)
        # The bridge's subscription to pressure_command has no publisher to come with: under
        # load its discovery lagged the data topics' (a fresh-clone failure), so wait for it.
        listed = probe.wait_for_topics([names.PRESSURE_COMMAND], timeout=30, publisher=False)
        for cam in CAMERAS:
            probe.node.create_subscription(
                PointStamped, names.pixel_point(cam, 'hand'),
                lambda m, c=cam: pixels.__setitem__(c, pixels[c] + 1), qos_profile(qos.STATE))
        deadline = time.monotonic() + 60
        while len(seen) < 5 and time.monotonic() < deadline:
            time.sleep(0.1)
    # No world point: the nodes' own logs say why (the detector warns of cameras that never
    # pair, and logs its first world point), and whether the pixel points still flowed.
    assert len(seen) >= 5, f'hand pixel points meanwhile: {pixels}\n' + hw.text + ''.join(
        f'\n--- {n}.log\n' + (tmp_path / 'run' / f'{n}.log').read_text()[-3000:]
        for n in ('target_detector', 'camera_left', 'camera_right')
        if (tmp_path / 'run' / f'{n}.log').is_file())
    model = mujoco.MjModel.from_xml_path(str(model_path('softarm')))
    errors = [np.linalg.norm(p - scene_markers(model, snap)['hand']) for p, snap in seen]
    assert np.median(errors) < 0.005, errors   # the vented arm hangs still: 5 mm
    assert '/' + names.PRESSURE_COMMAND in listed, listed   # commands only when asked to move
    assert not [t for t in listed if t.startswith('/sim/') or t == '/clock'], listed
    pids = hw.pids()
    assert {'emulate-drive', 'servo_bridge', 'camera_left', 'camera_right'} <= set(pids)
    hw.kill()
    assert not [n for n, p in pids.items() if alive(p)], f'processes left:\n{hw.text}'


SMALL_PRACTICE = """
cerebellar_corrector:
  ros__parameters:
    max_iterations: 3
"""


def _half_size_cameras(tmp_path) -> str:
    """Parameter sections for the emulated cameras at 320 x 240 (the two cameras rendering
    640 x 480 frames were most of this test's CPU): each with config/emulated's calibration
    scaled to that size as a 2 x 2 binned sensor sees it (f / 2, (c + 0.5) / 2 - 0.5 in
    pixel-index coordinates; distortion is in normalized coordinates, so it stays)."""
    import dataclasses

    from softarm_control.vision.calibration import calibration_to_yaml, load_calibration
    from softarm_core.paths import config_dir
    def binned(m: np.ndarray) -> np.ndarray:
        """K (3, 3) or P (3, 4) of the binned sensor: pixel rows halved, c shifted."""
        out = m.copy()
        out[:2] *= 0.5
        out[:2, 2] -= 0.25
        return out

    text = ''
    for cam in CAMERAS:
        cal = load_calibration(config_dir() / 'emulated' / f'{cam}_calibration.yaml')
        half = dataclasses.replace(cal, width=cal.width // 2, height=cal.height // 2,
                                   k=binned(cal.k), projection=binned(cal.projection))
        path = tmp_path / f'{cam}_calibration_320.yaml'
        path.write_text(calibration_to_yaml(half))
        text += (f'camera_{cam}:\n  ros__parameters:\n    width: {half.width}\n'
                 f'    height: {half.height}\n    calibration_file: {path}\n')
    return text


@pytest.mark.heavy(70)
def test_demo_hardware_emulate_is_scored_by_the_cameras(tmp_path, script_cleanup):
    """demo.sh --hardware --emulate, small (320 x 240 frames): virtual targets, camera scores
    in results.json, and the emulator's ground truth beside them agreeing with the cameras per
    reach."""
    small = tmp_path / 'small.yaml'
    small.write_text(SMALL_PRACTICE + _half_size_cameras(tmp_path))
    run_dir = tmp_path / 'run'
    # One target: the cameras' score and the emulator's truth are compared per reach of each
    # stage; a second target added three reaches and a practice, at the real time of the
    # hardware path.
    demo = Script(['launch/demo.sh', '--hardware', '--emulate', '--steps', '20', '--targets', '1',
                   '--params', str(small), '--run-dir', str(run_dir)], script_env(next_domain_id()))
    script_cleanup.append(demo)
    assert demo.wait(timeout=600) == 0, demo.text
    assert 'softarm_sim' not in demo.pids()
    results = json.loads((run_dir / 'results.json').read_text())
    assert results['scored_by'] == 'cameras' and results['complete']
    truth = results['ground_truth']
    s = results['summary']
    assert s['basic']['scored_targets'] == 1 and s['cerebellar']['scored_targets'] == 1
    assert s['basic']['mean_error_pct'] < s['untrained']['mean_error_pct']
    # the corrected reach of the one target (the basic stage's too) was reported, not waited
    # out: with the reach left on, the stale reach of the basic stage's last frame was 'the
    # same target', and the stage sat out its 30 s timeout
    assert s['corrected']['scored_targets'] == 1
    assert not [n for n in results['notes'] if 'corrected reach of' in n], results['notes']
    for stage in ('untrained', 'basic', 'cerebellar'):
        cams = [t[f'{stage}_m'] for t in results['targets']]
        # the same reach, by the cameras and by the emulator's truth: triangulation error only
        np.testing.assert_allclose(cams, truth['errors_m'][stage], atol=0.02)
    targets = json.loads((run_dir / 'virtual_targets.json').read_text())
    for t in targets:   # each virtual target is where the cameras saw the hand
        assert np.linalg.norm(np.subtract(t['point'], t['truth'])) < 0.01
