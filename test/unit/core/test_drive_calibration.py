"""Calibration file: conversions and the errors of a bad file."""

import math

import numpy as np
import pytest
import yaml

from softarm_core.drive_calibration import (
    CalibrationError,
    load_calibration,
    parse_calibration,
    resolve_calibration_path,
)

JOINT = dict(name='j0', counts_per_rev=4000, zero_count=100, direction=-1, units_per_kpa=50.0,
             offset_units=1000)


def tree(**over):
    return {'version': 1, 'joints': [{**JOINT, **over}, {**JOINT, 'name': 'j1', 'direction': 1}]}


def test_shipped_file_loads_and_names_the_softarm_joints():
    cal = load_calibration(resolve_calibration_path('drive_calibration.yaml'))
    assert cal.joint_names == ('shoulder_yaw', 'shoulder_pitch', 'elbow', 'wrist_pitch',
                               'wrist_roll')
    assert cal.max_kpa > 600


def test_conversions():
    cal = parse_calibration(tree())
    # +1000 counts from zero = a quarter turn, sign from `direction`.
    np.testing.assert_allclose(cal.counts_to_rad(np.array([1100, 1100])),
                               [-math.pi / 2, math.pi / 2])
    rad = np.array([0.3, -1.2])
    np.testing.assert_allclose(cal.counts_to_rad(cal.rad_to_counts(rad)), rad,
                               atol=2 * math.pi / 4000)
    kpa = np.array([[0.0, 100.0], [12.34, 1.0]])
    units = cal.kpa_to_units(kpa)
    np.testing.assert_array_equal(units, [[1000, 6000], [1617, 1050]])
    np.testing.assert_allclose(cal.units_to_kpa(units), kpa, atol=0.01)
    assert cal.min_kpa == -20.0 and cal.max_kpa == pytest.approx((65535 - 1000) / 50)
    with pytest.raises(ValueError, match='drive range'):
        cal.kpa_to_units(np.array([[0.0, 2000.0], [0.0, 0.0]]))
    with pytest.raises(ValueError, match='shape'):
        cal.kpa_to_units(np.zeros((3, 2)))


@pytest.mark.parametrize('over, match', [
    (dict(counts_per_rev=0), r'joints\[0\].counts_per_rev: must be > 0'),
    (dict(counts_per_rev=1.5), r'counts_per_rev: expected an integer'),
    (dict(direction=2), r'direction: must be 1 or -1'),
    (dict(units_per_kpa=-1.0), r'units_per_kpa: must be > 0'),
    (dict(units_per_kpa=float('nan')), r'units_per_kpa: expected a finite number'),
    (dict(offset_units=70000), r'offset_units: must be in'),
    (dict(name=''), r'name: expected a non-empty string'),
    (dict(name='j1'), r'duplicate joint names'),
    (dict(colour='red'), r"unknown \['colour'\]"),
])
def test_bad_values_are_named(over, match):
    with pytest.raises(CalibrationError, match=match):
        parse_calibration(tree(**over), 'cal.yaml')


def test_bad_files(tmp_path):
    with pytest.raises(CalibrationError, match='no such calibration file'):
        load_calibration(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('joints: [unclosed')
    with pytest.raises(CalibrationError, match='not valid YAML'):
        load_calibration(bad)
    bad.write_text(yaml.safe_dump({'version': 2, 'joints': []}))
    with pytest.raises(CalibrationError, match='version 2, expected 1'):
        load_calibration(bad)
    bad.write_text(yaml.safe_dump({'version': 1, 'joints': []}))
    with pytest.raises(CalibrationError, match='1..16 entries'):
        load_calibration(bad)
