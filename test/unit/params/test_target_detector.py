"""The target_detector sections of config/*.yaml: valid, and the cameras each arm has."""

from __future__ import annotations

import pytest

from softarm_control.params.target_detector import TargetDetectorConfig, load_detector_config
from softarm_control.vision.detector import DetectorConfig
from softarm_core.config import ConfigError, from_params
from softarm_sim.arms import make_arm


@pytest.mark.parametrize('arm', ['planar', 'limb3d', 'softarm'])
def test_sim_arms_list_their_cameras_and_default_colors(arm):
    cfg = load_detector_config(arm)
    sim = make_arm(arm)
    try:
        assert tuple(cfg.cameras) == sim.camera_names
    finally:
        sim.close()
    assert cfg.detector == DetectorConfig()   # the YAML spells out the simulator's defaults


def test_hardware_section_is_valid():
    assert load_detector_config('hardware').cameras == ['left', 'right']


@pytest.mark.parametrize('params, match', [
    ({'cameras': []}, 'at least one camera'),
    ({'cameras': ['a', 'a']}, 'duplicates'),
    ({'cameras': ['left/x']}, 'non-empty identifier'),
    ({'min_confidence': 2.0}, 'min_confidence'),
    ({'camera_timeout_s': 0.0}, 'camera_timeout_s'),
    ({'detector.hand.v_min': 300}, 'v_min'),
    ({'detectr.hand.v_min': 3}, 'unknown'),
])
def test_bad_values_name_the_key(params, match):
    with pytest.raises(ConfigError, match=match):
        from_params(TargetDetectorConfig, params)
