"""`python -m softarm_control.bench.physics`: docs/simulator.md's physics figures, small."""

import json

import pytest

from softarm_control.bench import physics


def test_small_run_prints_every_figure_and_the_softarm_shows_hysteresis(capsys):
    assert physics.main(['--repeat-commands', '2', '--previous', '2', '--settle-commands', '3',
                         '--json']) == 0
    text = capsys.readouterr().out
    out = json.loads(text.strip().splitlines()[-1])
    assert len(out['hysteresis_rad']) == 5
    # friction keeps the way down above the way up (measurable: > 5 encoder steps, 7.7 mrad)
    assert min(out['hysteresis_rad']) > 0.0077
    assert set(out['repeatability']) == {'planar', 'limb3d', 'softarm'}
    # the servo arms land where they are sent; the pneumatic arm's landing depends on its past
    assert out['repeatability']['softarm']['median_mm'] > \
        10 * max(out['repeatability'][a]['median_mm'] for a in ('planar', 'limb3d'))
    assert out['gravity_sag_rad'] > 0.01
    assert out['settling']['settled'] == 3
    assert 'hysteresis at the ramp centre' in text and 'settling' in text


def test_sizes_below_one_are_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        physics.main(['--previous', '0'])
    assert exc.value.code == 2
    assert '--previous must be at least 1' in capsys.readouterr().err
