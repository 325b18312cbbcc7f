"""The arms and their kinds are defined once; the command topic follows the kind."""

import pytest

from softarm_core.arms import ARM_KINDS, ARMS, arm_kind, pressure_driven
from softarm_core.config import ConfigError, check_arm
from softarm_core.paths import arm_config
from softarm_msgs import names
from softarm_sim.arms import SoftArm, make_arm


def test_every_arm_has_a_kind_a_config_file_and_a_model():
    assert set(ARMS) == set(ARM_KINDS) == {'planar', 'limb3d', 'softarm'}
    for arm in ARMS:
        assert arm_config(arm).is_file()


@pytest.mark.parametrize('arm', ARMS)
def test_the_kind_decides_the_simulated_arm_and_the_command_topic(arm):
    sim = make_arm(arm)
    try:
        assert isinstance(sim, SoftArm) == pressure_driven(arm)
    finally:
        sim.close()
    assert names.command_topic(arm) == (names.PRESSURE_COMMAND if arm_kind(arm) == 'pressure'
                                        else names.JOINT_COMMAND)


def test_unknown_arm_is_named_in_the_error():
    with pytest.raises(ValueError, match="'octopus' is not one of"):
        pressure_driven('octopus')
    with pytest.raises(ConfigError, match="arm: 'octopus'"):
        check_arm('octopus')
