"""Calibration files: the ROS camera_calibration format and extrinsics, and their errors."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from softarm_control.vision.calibration import (
    CalibrationError,
    calibration_to_yaml,
    load_calibration,
    load_extrinsics,
    parse_calibration,
    parse_extrinsics,
)

# As written by ROS camera_calibration's cameracalibrator (values of a real 640x480 webcam).
ROS_FILE = """\
image_width: 640
image_height: 480
camera_name: left
camera_matrix:
  rows: 3
  cols: 3
  data: [612.3, 0, 318.2, 0, 611.8, 241.7, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.101, -0.231, 0.0012, -0.0008, 0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [615.1, 0, 317.9, 0, 0, 614.6, 241.2, 0, 0, 0, 1, 0]
"""


def test_reads_the_ros_format(tmp_path):
    path = tmp_path / 'left.yaml'
    path.write_text(ROS_FILE)
    cal = load_calibration(path)
    assert (cal.camera_name, cal.width, cal.height, cal.distortion_model) == ('left', 640, 480, 'plumb_bob')
    assert cal.k[0, 0] == 612.3 and cal.k[1, 2] == 241.7 and cal.k.shape == (3, 3)
    assert cal.distortion.tolist() == [0.101, -0.231, 0.0012, -0.0008, 0.0]
    assert cal.projection.shape == (3, 4) and cal.projection[0, 0] == 615.1
    again = parse_calibration(yaml.safe_load(calibration_to_yaml(cal)))
    assert np.array_equal(again.k, cal.k) and np.array_equal(again.projection, cal.projection)


def broken(change):
    tree = yaml.safe_load(ROS_FILE)
    change(tree)
    return tree


@pytest.mark.parametrize('change, match', [
    (lambda t: t.pop('camera_matrix'), "missing key 'camera_matrix'"),
    (lambda t: t.update(image_width=0), 'image_width/image_height must be positive'),
    (lambda t: t['camera_matrix'].update(rows=2), 'camera_matrix is 2x3, expected 3x3'),
    (lambda t: t['camera_matrix'].update(data=[1, 2, 3]), 'camera_matrix.data has 3 values'),
    (lambda t: t['camera_matrix'].update(data=[0, 0, 1, 0, 0, 1, 0, 0, 1]), 'not a pinhole K'),
    (lambda t: t['camera_matrix']['data'].__setitem__(2, float('nan')), 'NaN or inf'),
    (lambda t: t.update(distortion_model='fisheye'), "distortion_model 'fisheye' is not supported"),
    (lambda t: t['distortion_coefficients'].update(cols=3, data=[0, 0, 0]), 'takes'),
    (lambda t: t['projection_matrix'].update(cols=3), 'projection_matrix is 3x3, expected 3x4'),
    (lambda t: t.update(camera_matrix=[1, 2]), 'must be a mapping with rows, cols and data'),
])
def test_calibration_errors_name_the_key(change, match):
    with pytest.raises(CalibrationError, match=match):
        parse_calibration(broken(change), 'left.yaml')


def test_file_errors(tmp_path):
    with pytest.raises(CalibrationError, match='no such calibration file'):
        load_calibration(tmp_path / 'nope.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('image_width: [1,\n')
    with pytest.raises(CalibrationError, match='YAML'):
        load_calibration(bad)
    bad.write_text('- 1\n- 2\n')
    with pytest.raises(CalibrationError, match='mapping'):
        load_calibration(bad)


def test_extrinsics_rotation_or_quaternion(tmp_path):
    r = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])   # a proper rotation (x about 90 deg)
    path = tmp_path / 'left_pose.yaml'
    path.write_text(yaml.safe_dump({'camera_name': 'left', 'position': [0.1, 2.0, 1.4],
                                    'rotation': {'rows': 3, 'cols': 3, 'data': r.ravel().tolist()}}))
    ext = load_extrinsics(path)
    assert np.allclose(ext.rotation, r) and ext.position.tolist() == [0.1, 2.0, 1.4]
    q = parse_extrinsics({'position': [0, 0, 1], 'orientation': [0, 0, np.sin(0.5), np.cos(0.5)]})
    assert np.allclose(q.rotation, [[np.cos(1), -np.sin(1), 0], [np.sin(1), np.cos(1), 0], [0, 0, 1]])


@pytest.mark.parametrize('tree, match', [
    ({'rotation': {'rows': 3, 'cols': 3, 'data': [1, 0, 0, 0, 1, 0, 0, 0, 1]}}, "missing key 'position'"),
    ({'position': [0, 1]}, 'position must be 3 finite numbers'),
    ({'position': [0, 0, 0]}, 'exactly one of rotation'),
    ({'position': [0, 0, 0], 'orientation': [0, 0, 1]}, r'orientation must be \[qx'),
    ({'position': [0, 0, 0], 'rotation': {'rows': 3, 'cols': 3, 'data': [2, 0, 0, 0, 1, 0, 0, 0, 1]}},
     'not a proper rotation'),
    ({'position': [0, 0, 0], 'orientation': [0, 0, 0, 1], 'frame_id': 'base'}, "must be in 'world'"),
])
def test_extrinsics_errors(tree, match):
    with pytest.raises(CalibrationError, match=match):
        parse_extrinsics(tree, 'pose.yaml')
