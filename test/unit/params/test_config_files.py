"""The shipped parameter files agree with each other where two nodes must use one value."""

import pytest

from softarm_control.params.cerebellar_corrector import load_corrector_config
from softarm_core.config import load_node_params
from softarm_core.paths import arm_config


def test_corrector_pressures_match_the_simulated_softarm():
    """The corrector turns V into pressures with the same stiffness the simulator uses for
    motor vectors, so a map learnt in-process means the same postures over the graph."""
    sim = load_node_params(arm_config('softarm'), 'softarm_sim')
    corrector = load_corrector_config('softarm')
    assert corrector.stiffness_kpa == sim['model.pneumatics.stiffness_kpa']
    assert corrector.max_kpa == sim['model.pneumatics.max_kpa']


def test_corrector_never_exceeds_the_bridge_limits_on_hardware():
    bridge = load_node_params(arm_config('hardware'), 'servo_bridge')
    corrector = load_corrector_config('hardware')
    assert bridge['min_kpa'] <= 0.0
    assert corrector.max_kpa <= bridge['max_kpa']
    assert corrector.hold_rate_hz > 0
    assert 1.0 / corrector.hold_rate_hz < bridge.get('watchdog_timeout_s', 0.2)


@pytest.mark.parametrize('arm', ['planar', 'limb3d', 'softarm'])
def test_every_node_reads_the_same_cameras(arm):
    cams = {node: load_node_params(arm_config(arm), node).get('cameras')
            for node in ('target_detector', 'sofm_controller', 'cerebellar_corrector')}
    assert len({tuple(c) for c in cams.values()}) == 1, cams
