"""`launch/sim.sh planar --view` with the map babbling: a WebSocket client subscribes to the
live view and finds a real camera frame with the detections on it, lattice points that move
as the map learns, the arm's joint angles and its transforms from the URDF."""

import socket

import cv2
import numpy as np
import pytest

from helpers.foxglove_client import FoxgloveClient
from helpers.launch_script import Script, script_env
from helpers.ros_graph import next_domain_id

pytestmark = pytest.mark.integration

JOINTS = ['shoulder', 'elbow', 'wrist']
RANGES = {'shoulder': (-1.5708, 1.5708), 'elbow': (0.0, 2.6), 'wrist': (-1.5708, 1.5708)}
CAM = 'overhead'


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _lattice_points(msg: dict) -> np.ndarray:
    points = next(p for p in msg['points'] if p.get('type') == 'POINTS')['points']
    return np.array([[p['x'], p['y']] for p in points])


@pytest.fixture
def view(tmp_path):
    params = tmp_path / 'babble.yaml'
    params.write_text('sofm_controller:\n  ros__parameters:\n    mode: babble\n'
                      '    lattice_period_s: 0.2\n'
                      'softarm_sim:\n  ros__parameters:\n    speed_factor: 2.0\n')
    port = _free_port()
    script = Script(['launch/sim.sh', 'planar', '--view', '--view-port', str(port),
                     '--params', str(params), '--run-dir', str(tmp_path / 'run')],
                    script_env(next_domain_id()))
    client = None
    try:
        script.wait_for_line(r'graph up', timeout=150)
        assert f'live view: ws://127.0.0.1:{port}' in script.text
        assert '/camera/overhead/lattice' in (tmp_path / 'run' / 'foxglove_layout.json').read_text()
        client = FoxgloveClient(f'ws://127.0.0.1:{port}')
        yield client
    finally:
        if client is not None:
            client.close()
        script.kill()


@pytest.mark.heavy(25)
def test_the_live_view_shows_frames_detections_the_unfolding_map_and_the_arm(view):
    client = view
    image_t, detections_t, lattice_t = (f'/camera/{CAM}/{c}' for c in
                                        ('image', 'detections', 'lattice'))
    topics = [image_t, detections_t, lattice_t, '/joint_states', '/tf', '/robot', '/reach']
    client.subscribe(topics)

    # A real frame: the rendered scene, with the hand marker's green where the detector saw it.
    detections = client.wait_for(detections_t, timeout=60, condition=lambda m: any(
        c['outline_color'].get('g', 0) == 1.0 for c in m.get('circles', [])))[0]
    hand = next(c['position'] for c in detections['circles'] if c['outline_color'].get('g') == 1.0)
    frames = client.wait_for(image_t, count=3, timeout=60)
    rgb = [cv2.cvtColor(cv2.imdecode(np.frombuffer(f['data'], np.uint8), cv2.IMREAD_COLOR),
                        cv2.COLOR_BGR2RGB) for f in frames]
    assert all(im.shape == (480, 640, 3) for im in rgb)
    assert frames[0]['frame_id'] == f'{CAM}_optical'
    green = [(im[..., 1] > 180) & (im[..., 0] < 90) & (im[..., 2] < 90) for im in rgb]
    assert all(g.sum() > 50 for g in green)             # the hand marker in every frame
    assert 0 <= hand['x'] <= 640 and 0 <= hand['y'] <= 480

    # The lattice over the image, moving as the map babbles.
    first = _lattice_points(client.wait_for(lattice_t, timeout=60)[0])
    assert first.shape == (400, 2)                       # the 20 x 20 lattice of config/planar.yaml
    moved = client.wait_for(lattice_t, timeout=90, condition=lambda m: np.abs(
        _lattice_points(m) - first).max() > 5.0)[0]
    assert np.all(np.isfinite(_lattice_points(moved)))

    # The arm: joint angles of joint_states, and the URDF's transforms at them.
    states = client.wait_for('/joint_states', count=2, timeout=30)
    for msg in states:
        joints = {j['name']: j['position'] for j in msg['joints']}
        assert list(joints) == JOINTS
        for name, q in joints.items():
            lo, hi = RANGES[name]
            assert lo - 0.05 <= q <= hi + 0.05
    tf = client.wait_for('/tf', timeout=30)[0]['transforms']
    assert {(t['parent_frame_id'], t['child_frame_id']) for t in tf} >= {
        ('world', 'upper_arm'), ('upper_arm', 'forearm'), ('forearm', 'hand'),
        ('hand', 'hand_marker'), ('world', f'{CAM}_optical')}
    robot = client.wait_for('/robot', timeout=30)[0]
    assert {e['frame_id'] for e in robot['entities']} >= {'upper_arm', 'forearm', 'hand'}
    reach = client.wait_for('/reach', timeout=30)[0]
    assert reach['error_mm'] > 0 and len(reach['target']) == 3
