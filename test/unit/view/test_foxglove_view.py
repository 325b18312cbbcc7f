"""FoxgloveView over a real WebSocket: a client subscribes and decodes what each channel holds."""

import json
import time

import cv2
import numpy as np
import pytest

from helpers.foxglove_client import FoxgloveClient
from softarm_control.view.foxglove_view import FoxgloveView, lattice_edges
from softarm_control.view.layout import layout_json
from softarm_control.view.reach_tracker import ReachTracker
from softarm_core.config import ConfigError
from softarm_core.urdf import parse_urdf
from softarm_sim.urdf import arm_urdf

TOPICS = ['/camera/overhead/image', '/camera/overhead/detections', '/camera/overhead/lattice',
          '/tf', '/robot', '/joint_states', '/reach', '/ground_truth']


def _until(shown, timeout=10.0):
    """Until `shown()` is true: a subscription reaches the server asynchronously."""
    deadline = time.monotonic() + timeout
    while not shown():
        assert time.monotonic() < deadline, 'the view never had a subscriber'
        time.sleep(0.01)


@pytest.fixture
def view_and_client():
    view = FoxgloveView(port=0)
    client = FoxgloveClient(view.url)
    yield view, client
    client.close()
    view.close()


def test_every_channel_carries_what_it_was_given(view_and_client):
    view, client = view_and_client
    model = parse_urdf(arm_urdf('planar'))
    view.show_detection('overhead', 'hand', np.array([0.0, 0.0]), 5)   # makes the camera's channels
    client.subscribe(TOPICS)
    view.set_robot(model)
    rgb = np.zeros((48, 64, 3), np.uint8)
    rgb[10:20, 30:40] = (0, 255, 0)
    _until(lambda: view.show_image('overhead', rgb, 1_000_000_007, 'overhead_optical'))
    view.show_detection('overhead', 'hand', np.array([34.5, 14.5]), 1_000_000_007)
    view.show_detection('overhead', 'target', np.array([10.0, 40.0]), 1_000_000_007)
    grid = np.stack(np.meshgrid(np.arange(3.0), np.arange(2.0), indexing='ij'), axis=-1) * 10
    view.show_lattice('overhead', grid, 1_000_000_007)
    view.show_joints(['shoulder', 'elbow', 'wrist'], np.array([0.1, 1.2, -0.3]), np.zeros(3), 2_000)
    view.show_points(np.array([0.3, 0.35, 0.09]), np.array([0.3, 0.25, 0.09]), 2_000)

    image = client.wait_for('/camera/overhead/image')[0]
    assert image['format'] == 'jpeg' and image['frame_id'] == 'overhead_optical'
    assert image['timestamp'] == '1970-01-01T00:00:01.000000007Z'     # the graph's stamp
    decoded = cv2.cvtColor(cv2.imdecode(np.frombuffer(image['data'], np.uint8), cv2.IMREAD_COLOR),
                           cv2.COLOR_BGR2RGB)
    assert decoded.shape == rgb.shape
    r, g, b = decoded[12:18, 32:38].reshape(-1, 3).mean(axis=0)    # inside the green square
    assert g > 200 and r < 60 and b < 60
    assert decoded[30:, :20].max() < 30                             # the black elsewhere
    detections = client.wait_for('/camera/overhead/detections', condition=lambda m:
                                 len(m.get('circles', [])) == 2)[0]
    centres = sorted((c['position']['x'], c['position']['y']) for c in detections['circles'])
    assert centres == [(10.5, 40.5), (35.0, 15.0)]      # + 0.5: Foxglove's pixel origin
    lattice = client.wait_for('/camera/overhead/lattice')[0]
    lines, points = lattice['points']
    assert len(points['points']) == 6 and len(lines['points']) == 2 * len(lattice_edges((3, 2)))
    assert points['points'][5] == {'x': 20.5, 'y': 10.5}
    joints = client.wait_for('/joint_states')[0]['joints']
    assert [(j['name'], j['position']) for j in joints] == [('shoulder', 0.1), ('elbow', 1.2),
                                                           ('wrist', -0.3)]
    tf = client.wait_for('/tf')[0]['transforms']
    assert {t['child_frame_id'] for t in tf} == set(model.links) - {'world'}
    elbow = next(t for t in tf if t['child_frame_id'] == 'forearm')
    assert elbow['parent_frame_id'] == 'upper_arm'
    assert elbow['rotation']['z'] == pytest.approx(np.sin(1.2 / 2))   # about z by 1.2 rad
    robot = client.wait_for('/robot')[0]['entities']
    assert {e['frame_id'] for e in robot} >= {'world', 'upper_arm', 'forearm', 'hand', 'hand_marker'}
    reach = client.wait_for('/reach')[0]
    assert reach['target_index'] == 0 and reach['error_mm'] == pytest.approx(100.0)
    truth = client.wait_for('/ground_truth')[0]['entities'][0]
    assert truth['frame_id'] == 'world' and len(truth['spheres']) == 2


def test_frames_are_rate_limited_and_dropped_without_a_client():
    now = [0.0]
    view = FoxgloveView(port=0, clock=lambda: now[0])
    try:
        rgb = np.zeros((8, 8, 3), np.uint8)
        assert not view.show_image('c', rgb, 1, 'c_optical')          # nobody watches
        client = FoxgloveClient(view.url)
        try:
            client.subscribe(['/camera/c/image'])
            _until(lambda: view.show_image('c', rgb, 2, 'c_optical') or now.__setitem__(0, now[0] + 1))
            assert not view.show_image('c', rgb, 3, 'c_optical')      # within 1 / 10 Hz
            now[0] += 0.11
            assert view.show_image('c', rgb, 4, 'c_optical')
        finally:
            client.close()
    finally:
        view.close()


def test_a_busy_port_is_a_config_error():
    view = FoxgloveView(port=0)
    try:
        with pytest.raises(ConfigError, match='port'):
            FoxgloveView(port=view.port)
    finally:
        view.close()


def test_lattice_edges_join_neighbours_only():
    edges = lattice_edges((2, 3))      # flat index = 3 * i + j
    assert sorted(map(tuple, edges.tolist())) == [(0, 1), (0, 3), (1, 2), (1, 4), (2, 5),
                                                  (3, 4), (4, 5)]
    assert len(lattice_edges((5,))) == 4


def test_reach_tracker_scores_each_target_where_the_hand_ended():
    tracker = ReachTracker()
    t1, t2 = np.array([0.3, 0.3, 0.1]), np.array([0.1, 0.4, 0.1])
    assert tracker.update(t1, np.array([0.0, 0.3, 0.1])).error_m == pytest.approx(0.3)
    state = tracker.update(t1 + 1e-4, t1 + [0.01, 0, 0])      # jitter below 1 mm: same target
    assert state.target_index == 0 and state.error_m == pytest.approx(0.01, abs=2e-4)
    state = tracker.update(t2, t1)
    assert state.target_index == 1 and state.final_errors_m == [pytest.approx(0.01, abs=2e-4)]
    assert state.as_json()['final_errors_mm'] == [pytest.approx(10.0, abs=0.2)]


def test_reach_tracker_refuses_points_too_far_off_to_measure_and_keeps_its_state():
    """Finite coordinates near 1e308 (the viewer's message fuzz sends them) overflow the
    distance: a ValueError, no RuntimeWarning, and the targets so far unchanged."""
    import warnings
    tracker = ReachTracker()
    t1 = np.array([0.3, 0.3, 0.1])
    tracker.update(t1, t1 + [0.01, 0, 0])
    far = np.array([1e308, -1e308, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter('error')              # a RuntimeWarning fails the test
        for target, hand in ((t1, far), (far, far), (-far, far)):
            with pytest.raises(ValueError, match='overflows'):
                tracker.update(target, hand)
    state = tracker.update(t1, t1)
    assert state.target_index == 0 and state.final_errors_m == [] and state.error_m == 0.0


def test_the_layout_shows_the_views_channels():
    text = layout_json(['left', 'right'])
    layout = json.loads(text)
    assert layout['content']['type'] == 'split'
    for topic in ('/camera/left/image', '/camera/right/lattice', '/camera/left/detections',
                  '/robot', '/reach.error_mm'):
        assert f'"{topic}"' in text
    assert '/camera/overhead' not in text
