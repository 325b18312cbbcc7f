"""Emulated cameras: the scene file round trip, and renderings of the emulator's arm state."""

import numpy as np
import pytest

from softarm_control.vision.detector import MarkerDetector
from softarm_sim.arms import load_arm_config, make_arm
from softarm_sim.cameras import Snapshot
from softarm_sim.emulated_camera import (
    EmulatedCamera,
    SceneFileError,
    SceneWriter,
    decode_snapshot,
    encode_snapshot,
    read_scene,
    scene_markers,
)


@pytest.fixture(scope='module')
def arm():
    a = make_arm('softarm', load_arm_config('softarm'))
    yield a
    a.close()


def test_snapshot_round_trip_and_bad_files(tmp_path):
    snap = Snapshot(np.arange(5.0), np.ones((2, 3)), np.full((2, 4), 0.5), 123_456_789)
    back = decode_snapshot(encode_snapshot(snap))
    assert back.time_ns == snap.time_ns
    for a, b in ((back.qpos, snap.qpos), (back.mocap_pos, snap.mocap_pos),
                 (back.mocap_quat, snap.mocap_quat)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(SceneFileError, match='shorter than the header'):
        decode_snapshot(b'SA')
    with pytest.raises(SceneFileError, match='expected'):
        decode_snapshot(encode_snapshot(snap)[:-8])
    with pytest.raises(SceneFileError, match='not a scene file'):
        decode_snapshot(b'XXXX' + encode_snapshot(snap)[4:])
    with pytest.raises(SceneFileError, match='no scene file'):
        read_scene(tmp_path / 'missing')


def test_writer_paces_itself_and_removes_its_file(arm, tmp_path):
    writer = SceneWriter(tmp_path / 'scene', rate_hz=10.0)
    assert writer.maybe_write(arm.data, arm.time_ns, now=1.0)
    assert not writer.maybe_write(arm.data, arm.time_ns, now=1.05)   # within 0.1 s
    assert writer.maybe_write(arm.data, arm.time_ns, now=1.1)
    assert writer.writes == 2 and read_scene(tmp_path / 'scene').qpos.shape == (arm.model.nq,)
    writer.remove()
    assert not (tmp_path / 'scene').exists()
    with pytest.raises(ValueError, match='rate_hz'):
        SceneWriter(tmp_path / 'scene', rate_hz=0.0)


def test_cameras_see_the_arm_where_its_state_puts_it(arm, tmp_path):
    """The hand a camera renders from the scene file is where the arm's camera projects
    the arm's true hand (so the file carries the state the cameras need, whole)."""
    rng = np.random.default_rng(3)
    writer = SceneWriter(tmp_path / 'scene')
    cams = {n: EmulatedCamera('softarm', n, tmp_path / 'scene', 640, 480) for n in ('left', 'right')}
    detector = MarkerDetector()
    try:
        for _ in range(3):
            arm.reset()
            arm.apply_motor(rng.uniform(0.2, 0.8, arm.n_motors))
            arm.settle()
            writer.write(Snapshot.of(arm.data, arm.time_ns))
            truth = arm.marker_positions()
            for name, cam in cams.items():
                rgb, snap = cam.read()
                assert rgb.shape == (480, 640, 3) and snap.time_ns == arm.time_ns
                np.testing.assert_allclose(scene_markers(cam.model, snap)['hand'], truth['hand'],
                                           atol=1e-9)
                uv, _ = arm.camera(name).project(truth['hand'][None])
                found = detector.detect(rgb, ('hand',))['hand']
                assert found is not None
                assert np.linalg.norm(found.uv - uv[0]) < 2.0
    finally:
        for cam in cams.values():
            cam.close()


def test_bad_arm_or_camera_is_named(tmp_path):
    with pytest.raises(ValueError, match="no camera 'top'"):
        EmulatedCamera('softarm', 'top', tmp_path / 'scene', 64, 48)
    with pytest.raises(ValueError, match="no MuJoCo model for arm 'nope'"):
        EmulatedCamera('nope', 'left', tmp_path / 'scene', 64, 48)

