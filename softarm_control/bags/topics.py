"""Which topics `bag_record` takes by default: the contract of `softarm_msgs.names`.

Fixed topics, plus the per-camera and per-object topics of any camera that shows up on the
graph (or only of the cameras given). Left out by default: `clock` (replay makes its own
with `--clock`) and `camera/<cam>/annotated` (a debug view derived from image_raw); name
them explicitly to record them.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from softarm_msgs import names

FIXED: tuple[str, ...] = (
    names.JOINT_STATES, names.PRESSURE_COMMAND, names.MOTOR_COMMAND, names.JOINT_COMMAND,
    names.DIAGNOSTICS, names.SIM_SET_TARGET,
    *(names.visual_point(o) for o in names.OBJECTS),
    *(names.sim_point(o) for o in names.OBJECTS),
)

_CAMERA = re.compile(r'^camera/([A-Za-z0-9_]+)/[A-Za-z0-9_]+$')


def camera_topics(cam: str) -> tuple[str, ...]:
    """Every contract topic of camera `cam` that is recorded by default."""
    return (names.image_raw(cam), names.camera_info(cam), names.camera_pose(cam),
            *(names.pixel_point(cam, o) for o in names.OBJECTS))


def is_default_topic(topic: str, cameras: Sequence[str] | None = None) -> bool:
    """True if `topic` (relative or absolute) is recorded by default.

    cameras: None = any camera; else only the topics of these cameras.
    """
    topic = topic.lstrip('/')
    if topic in FIXED:
        return True
    match = _CAMERA.match(topic)
    if match is None:
        return False
    cam = match.group(1)
    if cameras is not None and cam not in cameras:
        return False
    return topic in camera_topics(cam)
