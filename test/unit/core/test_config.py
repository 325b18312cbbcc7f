"""Parameter files to typed configs: the same validation for nodes and in-process runs."""

from dataclasses import dataclass, field
from typing import Literal

import pytest

from softarm_core.config import ConfigError, field_keys, from_params, load_node_params
from softarm_core.paths import arm_config


@dataclass
class Inner:
    rate_hz: float = 10.0


@dataclass
class Cfg:
    steps: int = 3000
    mode: Literal['babble', 'reach'] = 'babble'
    shape: list[int] = field(default_factory=lambda: [20, 20])
    enabled: bool = True
    camera: Inner = field(default_factory=Inner)

    def validate(self) -> None:
        if self.steps <= 0:
            raise ConfigError(f'steps: must be positive, got {self.steps}')


def test_defaults_and_values():
    cfg = from_params(Cfg, {'steps': 5, 'shape': [3, 4, 5], 'camera.rate_hz': 30})
    assert cfg == Cfg(steps=5, shape=[3, 4, 5], camera=Inner(rate_hz=30.0))
    assert from_params(Cfg, {}) == Cfg()
    assert field_keys(Cfg)['camera.rate_hz'] == 10.0


@pytest.mark.parametrize('params, message', [
    ({'steps': 'many'}, "steps: expected an integer, got 'many'"),
    ({'steps': True}, 'steps: expected an integer'),
    ({'mode': 'dance'}, "mode: 'dance' is not one of"),
    ({'shape': 20}, 'shape: expected a list'),
    ({'shape': [20, 'x']}, r'shape\[1\]: expected an integer'),
    ({'enabled': 1}, 'enabled: expected true or false'),
    ({'stpes': 3}, r"unknown parameter\(s\) \['stpes'\]"),
    ({'camera.rate': 3}, r"unknown parameter\(s\) \['camera.rate'\]"),
    ({'steps': -1}, 'steps: must be positive'),
])
def test_errors_name_the_key(params, message):
    with pytest.raises(ConfigError, match=message):
        from_params(Cfg, params, where='node x')


def test_param_file_merges_shared_and_node_sections(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    arm: planar\n    steps: 1\n'
                    'sofm:\n  ros__parameters:\n    steps: 2\n    camera:\n      rate_hz: 5.0\n')
    assert load_node_params(path, 'sofm') == {'arm': 'planar', 'steps': 2, 'camera.rate_hz': 5.0}
    assert load_node_params(path, 'other') == {'arm': 'planar', 'steps': 1}


@pytest.mark.parametrize('text, message', [
    ('a: [unclosed', 'not valid YAML'),
    ('- 1\n- 2\n', 'expected a mapping'),
    ('node:\n  params: {}\n', "must hold exactly one key 'ros__parameters'"),
])
def test_bad_param_files(tmp_path, text, message):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_node_params(path, 'node')


def test_missing_file_and_unknown_arm(tmp_path):
    with pytest.raises(ConfigError, match='no such parameter file'):
        load_node_params(tmp_path / 'none.yaml', 'x')
    with pytest.raises(FileNotFoundError, match="no parameter file for arm 'tentacle'"):
        arm_config('tentacle')


@pytest.mark.parametrize('arm', ['planar', 'limb3d', 'softarm', 'hardware'])
def test_shipped_param_files_parse(arm):
    params = load_node_params(arm_config(arm), 'any_node')
    assert params['arm'] in ('planar', 'limb3d', 'softarm')


@dataclass
class Twice:
    left: Inner = field(default_factory=lambda: Inner(rate_hz=1.0))
    right: Inner = field(default_factory=lambda: Inner(rate_hz=2.0))


def test_nested_defaults_come_from_the_field_factory():
    cfg = from_params(Twice, {'right.rate_hz': 5.0})
    assert cfg == Twice(left=Inner(rate_hz=1.0), right=Inner(rate_hz=5.0))


def test_ros_parameters_of_every_node_are_not_config_typos():
    assert from_params(Cfg, {'use_sim_time': True, 'steps': 2}) == Cfg(steps=2)
