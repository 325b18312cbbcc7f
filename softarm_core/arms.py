"""The arms the project knows, and each arm's kind: how it is driven.

The one place that decides "is this arm pressure-driven": the nodes choose their command
topic by it (`softarm_msgs.names.command_topic`), the simulator its arm class.

- position servo (`planar`, `limb3d`): a motor vector in [0, 1] per joint on `joint_command`.
- pressure (`softarm`): agonist/antagonist McKibben muscle pairs, kPa on `pressure_command`.
"""

from __future__ import annotations

from typing import Literal

ArmKind = Literal['position_servo', 'pressure']

#: every arm (each with its config/<arm>.yaml and its MJCF model) and its kind
ARM_KINDS: dict[str, ArmKind] = {
    'planar': 'position_servo',
    'limb3d': 'position_servo',
    'softarm': 'pressure',
}
ARMS: tuple[str, ...] = tuple(ARM_KINDS)


def arm_kind(arm: str) -> ArmKind:
    """The kind of `arm`; ValueError naming the known arms for any other name."""
    try:
        return ARM_KINDS[arm]
    except KeyError:
        raise ValueError(f'arm: {arm!r} is not one of {list(ARMS)}') from None


def pressure_driven(arm: str) -> bool:
    """True for an arm driven by muscle pressures (kPa), False for position servos."""
    return arm_kind(arm) == 'pressure'
