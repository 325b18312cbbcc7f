"""Chessboard calibration: the emulated cameras calibrated through `softarm calibrate`'s
workflow from their own renderings recover the model's true intrinsics and poses.

Tolerances (640x480, a 9x6 board of 6 cm squares): focal lengths within 0.5 %, principal
point within 2 px, optical centre within 20 mm, optical axes within 0.5 degrees. Measured
with the default 20 views: fx/fy 0.1-0.2 % off, centre 8-10 mm off, axes 0.16-0.24 degrees.
"""

import argparse

import numpy as np
import pytest

from softarm_control.cli import calibrate
from softarm_control.vision.board_calibration import (
    BoardCalibrationError,
    calibrate_intrinsics,
    find_corners,
)
from softarm_control.vision.calibration import load_calibration, load_extrinsics
from softarm_core.board import Board
from softarm_core.paths import config_dir
from softarm_sim.calibration_board import BoardScene
from softarm_sim.emulated_camera import true_camera

F_REL, C_PX, POS_M, ROT_DEG = 0.005, 2.0, 0.020, 0.5


def rotation_error_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(a.T @ b) - 1) / 2, -1.0, 1.0))))


def assert_close_to_truth(cal_file, ext_file, camera: str) -> None:
    truth = true_camera('softarm', camera, 640, 480)
    cal, ext = load_calibration(cal_file), load_extrinsics(ext_file)
    assert (cal.width, cal.height) == (640, 480)
    np.testing.assert_allclose(np.diag(cal.k)[:2], np.diag(truth.k)[:2], rtol=F_REL)
    np.testing.assert_allclose(cal.k[:2, 2], truth.k[:2, 2], atol=C_PX)
    assert np.linalg.norm(ext.position - truth.position) < POS_M, ext.position - truth.position
    assert rotation_error_deg(ext.rotation, truth.rotation) < ROT_DEG


@pytest.fixture(scope='module')
def scene():
    s = BoardScene('softarm', Board())
    yield s
    s.close()


def test_emulated_workflow_recovers_the_true_camera(tmp_path):
    args = argparse.Namespace(board='9x6', square=0.06, emulate=True, arm='softarm',
                              cameras=['left'], views=12, width=640, height=480, seed=1,
                              image_dir=tmp_path / 'images', out_dir=tmp_path / 'out', camera=None,
                              images=[], reference=[])
    assert calibrate.run(args) == 0
    # the images and pose files are on disk: what a real rig's user would hand in
    assert len(list((tmp_path / 'images' / 'left').glob('view_*.png'))) == 12
    assert_close_to_truth(tmp_path / 'out' / 'left_calibration.yaml',
                          tmp_path / 'out' / 'left_extrinsics.yaml', 'left')


@pytest.mark.parametrize('camera', ['left', 'right'])
def test_committed_emulated_calibration_matches_the_model(camera):
    """config/emulated/ is `softarm calibrate --emulate`'s output; stale after a camera of
    the model moved, which this catches."""
    d = config_dir() / 'emulated'
    assert_close_to_truth(d / f'{camera}_calibration.yaml', d / f'{camera}_extrinsics.yaml', camera)


def test_corner_order_is_fixed_by_the_colour_pattern(scene):
    """Turned upside down, the image still gives corner 0 at the black outer square."""
    rng = np.random.default_rng(4)
    image = scene.intrinsic_views('left', 1, rng)[0]
    corners = find_corners(image, scene.board)
    turned = find_corners(image[::-1, ::-1].copy(), scene.board)
    assert corners is not None and turned is not None
    h, w = image.shape[:2]
    np.testing.assert_allclose(turned, np.array([w - 1, h - 1]) - corners, atol=0.3)


def test_too_few_views_and_bad_boards_are_named(scene):
    blank = np.zeros((480, 640, 3), np.uint8)
    with pytest.raises(BoardCalibrationError, match='found in 0 of 3 images'):
        calibrate_intrinsics([blank] * 3, scene.board)
    with pytest.raises(ValueError, match='one count odd and one even'):
        calibrate.parse_board('8x6', 0.06)
    with pytest.raises(ValueError, match='expected COLSxROWS'):
        calibrate.parse_board('nine', 0.06)


def test_cli_errors_are_one_line(tmp_path, capsys):
    args = argparse.Namespace(board='9x6', square=0.06, emulate=False, camera='left',
                              images=[str(tmp_path / '*.png')], reference=[], out_dir=tmp_path)
    assert calibrate.run(args) == 2
    err = capsys.readouterr().err
    assert err.startswith('calibrate: error: --images') and err.count('\n') == 1
