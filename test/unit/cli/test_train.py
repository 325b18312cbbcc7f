"""softarm train --bag: offline training from a babbling bag equals the online training."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from helpers import bad_bags
from softarm_control.bags.babble_recording import record_babbling
from softarm_control.cli.main import main as softarm
from softarm_control.cli.train import train_from_bag
from softarm_control.learning.sofm import MapDims, SensoryMotorMap
from softarm_control.params.sofm_controller import load_controller_config
from softarm_control.vision.observation import ProjectedObserver
from softarm_sim.arms import make_arm


@pytest.mark.parametrize('storage', ['sqlite3', 'mcap'])
def test_offline_map_equals_online_map(tmp_path: Path, storage: str):
    arm = make_arm('planar')
    cfg = load_controller_config('planar')
    online = SensoryMotorMap(cfg.map, MapDims('planar', 2, len(arm.joint_names), arm.n_motors))
    bag = tmp_path / 'babble'
    result, counts = record_babbling(arm, online, ProjectedObserver(0.5, seed=7), 80,
                                     np.random.default_rng(cfg.babble_seed), bag,
                                     storage=storage, progress=False)
    assert counts['motor_command'] == 80 and result.updates > 0
    offline, report = train_from_bag(bag, 'planar', progress=False)
    assert report.commands == 80
    assert report.samples == result.updates and report.invisible == result.invisible
    assert offline.t == online.t == result.updates
    # Pixels are stored as floats (r * size, then / size offline): equal up to rounding.
    np.testing.assert_allclose(offline.weights, online.weights, rtol=0, atol=1e-12)
    np.testing.assert_allclose(offline.motors, online.motors, rtol=0, atol=1e-12)
    # ...and a different seed gives a different map (the comparison can fail).
    other, _ = train_from_bag(bag, 'planar', seed=cfg.map.seed + 1, progress=False)
    assert np.abs(other.weights - online.weights).max() > 1e-3


def test_cli_trains_from_the_fixture(tmp_path: Path, capsys):
    out = tmp_path / 'map.npz'
    assert softarm(['train', '--bag', str(bad_bags.FIXTURE), '--arm', 'planar',
                    '--out', str(out)]) == 0
    smap = SensoryMotorMap.load(out, arm='planar')
    assert smap.t == 40
    assert '40 commands -> 40 samples' in capsys.readouterr().err


@pytest.mark.parametrize('make, match', [
    (lambda tmp: tmp / 'nope', 'no such bag'),
    (bad_bags.truncated, 'cannot open bag'),
    (bad_bags.corrupt, 'cannot open bag|corrupt'),
    (bad_bags.unknown_type, r"missing topic\(s\) \['motor_command'\]"),
])
def test_cli_bad_bags(tmp_path: Path, capsys, make, match):
    bag = make(tmp_path)
    out = tmp_path / 'map.npz'
    assert softarm(['train', '--bag', str(bag), '--arm', 'planar', '--out', str(out)]) == 1
    err = capsys.readouterr().err
    assert 'softarm train: error:' in err and str(bag) in err
    assert re.search(match, err), err
    assert not out.exists() and not list(tmp_path.glob('.map.npz*'))


def test_cli_missing_camera_topic_names_it(tmp_path: Path, capsys):
    assert softarm(['train', '--bag', str(bad_bags.FIXTURE), '--arm', 'planar', '--cameras',
                    'left', '--out', str(tmp_path / 'm.npz')]) == 1
    assert "missing topic(s) ['camera/left/hand_px']" in capsys.readouterr().err
