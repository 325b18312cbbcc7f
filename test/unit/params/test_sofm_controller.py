"""The sofm_controller section of every arm's parameter file loads and validates."""

from __future__ import annotations

import pytest
import yaml

from softarm_control.params.sofm_controller import load_controller_config
from softarm_core.config import ConfigError


@pytest.mark.parametrize('arm, cameras', [('planar', ['overhead']), ('limb3d', ['left', 'right']),
                                          ('softarm', ['left', 'right'])])
def test_every_arm_file_has_a_valid_section(arm, cameras):
    cfg = load_controller_config(arm)
    assert cfg.arm == arm and list(cfg.cameras) == cameras
    cfg.map.validate()


def _write(tmp_path, section):
    path = tmp_path / 'p.yaml'
    path.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'arm': 'planar',
                                                                'use_sim_time': True}},
                                    'sofm_controller': {'ros__parameters': section}}))
    return path


def test_bad_keys_are_named(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown parameter\(s\) \['map.latice'\]"):
        load_controller_config('planar', _write(tmp_path, {'map': {'latice': [3, 3]}}))
    with pytest.raises(ConfigError, match='settle_hold_s'):
        load_controller_config('planar', _write(tmp_path, {'settle_hold_s': 0}))
    with pytest.raises(ConfigError, match="arm is 'planar', expected 'softarm'"):
        load_controller_config('softarm', _write(tmp_path, {}))
    cfg = load_controller_config('planar', _write(tmp_path, {'map': {'lattice': [3, 4, 5]}}))
    assert cfg.map.n_neurons == 60
