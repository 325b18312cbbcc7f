"""`softarm experiment`: a small in-process run writes the contract's JSON keys."""

from __future__ import annotations

import argparse
import json

import pytest

from softarm_control.cli import experiment as experiment_cli
from softarm_control.learning.sofm import SensoryMotorMap


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    experiment_cli.add_arguments(parser)
    return parser.parse_args(list(argv))


def test_small_planar_run_writes_json_and_map(tmp_path, capsys):
    out, map_file = tmp_path / 'r.json', tmp_path / 'm.npz'
    args = parse('--arm', 'planar', '--steps', '150', '--targets', '10', '--seed', '2',
                 '--map', 'llm', '--corrections', '1', '--lattice', '6x6', '--quiet',
                 '--json', str(out), '--save-map', str(map_file))
    assert experiment_cli.run(args) == 0
    result = json.loads(out.read_text())
    for key in ('mean_error_pct', 'median_error_pct', 'p95_error_pct', 'workspace_extent_m',
                'steps', 'neurons', 'wall_s'):
        assert key in result, key
    assert result['steps'] == 150 and result['neurons'] == 36 and result['scored_targets'] == 10
    assert result['keep_best'] is True                 # the config's correction_keep_best
    assert isinstance(result['secant'], bool)          # and its correction_secant
    assert 0 < result['mean_error_pct'] < 100
    assert 'mean_error_pct' in capsys.readouterr().out
    smap = SensoryMotorMap.load(map_file, arm='planar')
    assert smap.shape == (6, 6) and smap.jacobians is not None


@pytest.mark.parametrize('argv, message', [
    (('--corrections', '2'), 'use --map llm'),
    (('--lattice', '20by20'), '--lattice'),
    (('--lattice', '2x2x2x2'), 'map.lattice'),
    (('--steps', '0'), '--steps'),
])
def test_bad_options_give_one_line_errors(argv, message, capsys):
    assert experiment_cli.run(parse('--quiet', *argv)) == 2
    err = capsys.readouterr().err
    assert message in err and 'Traceback' not in err


def test_keep_best_follows_the_config_unless_overridden():
    assert experiment_cli.make_context(parse()).config.correction_keep_best is True
    ctx = experiment_cli.make_context(parse('--no-keep-best'))
    assert ctx.config.correction_keep_best is False


def test_secant_follows_the_config_unless_overridden():
    from softarm_control.params.sofm_controller import load_controller_config
    for arm in ('planar', 'softarm'):
        default = load_controller_config(arm).correction_secant
        assert experiment_cli.make_context(parse('--arm', arm)).config.correction_secant \
            is default
        flag = '--no-secant' if default else '--secant'
        assert experiment_cli.make_context(parse('--arm', arm, flag)).config \
            .correction_secant is not default


def test_stages_table_is_extensible():
    assert 'basic' in experiment_cli.STAGES
    assert callable(experiment_cli.STAGES['basic'])
