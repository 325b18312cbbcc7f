"""Babbling in-process while writing what the graph would have published to a bag.

`record_babbling` runs the map's own training loop (`babbling.babble`) on an arm and an
observer wrapped so that every command, encoder reading and hand observation the loop uses
also goes into a bag, as the simulator, detector and controller would publish it:
`motor_command` when a command is applied, `joint_states` after settling and whenever the
loop reads the encoders, `camera/<cam>/hand_px` per camera for each observation, and (every
`frame_every` steps) `camera/<cam>/image_raw`, plus `camera_info` and the latched `pose`.
Bag times are the arm's simulated time (made strictly increasing, so ties keep their order).

So the map trained online here and the map `train_cli` trains offline from the bag see the
same samples: that is what the offline-equals-online test checks. It also makes the small
bag fixture of the tests (`scripts/make_bag_fixture.py`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from softarm_control.bags.storage import BagWriter, msgtype_of, offered_qos, to_cdr
from softarm_control.learning.babbling import BabbleResult, babble
from softarm_control.learning.sofm import SensoryMotorMap
from softarm_control.vision.observation import Observer, denormalize_pixels
from softarm_core.arm_api import Arm
from softarm_msgs import convert, names
from softarm_msgs.qos import COMMAND, IMAGE, LATCHED, STATE, QosSpec


class _Recorder:
    """Writes contract messages to a BagWriter, registering each topic on first use."""

    def __init__(self, writer: BagWriter) -> None:
        self.writer = writer
        self.last_ns = -1
        self.counts: dict[str, int] = {}

    def write(self, topic: str, msg: Any, stamp_ns: int, spec: QosSpec) -> None:
        if topic not in self.counts:
            self.writer.add_topic(topic, msgtype_of(msg),
                                  [offered_qos(spec.depth, spec.reliable, spec.latched)])
            self.counts[topic] = 0
        self.last_ns = max(int(stamp_ns), self.last_ns + 1)
        self.writer.write(topic, self.last_ns, to_cdr(msg))
        self.counts[topic] += 1


class RecordingArm:
    """An Arm that also records its commands and encoder readings (see the module doc)."""

    def __init__(self, arm: Arm, recorder: _Recorder) -> None:
        self._arm = arm
        self._rec = recorder

    def __getattr__(self, name: str) -> Any:  # everything else: the arm itself
        return getattr(self._arm, name)

    def apply_motor(self, motor: np.ndarray) -> None:
        self._arm.apply_motor(motor)
        self._rec.write(names.MOTOR_COMMAND, convert.motor_to_msg(motor), self._arm.time_ns,
                        COMMAND)

    def settle(self, vel_threshold: float | None = None, timeout_s: float | None = None) -> bool:
        settled = self._arm.settle(vel_threshold, timeout_s)
        self._joint_states(self._arm.joint_angles())
        return settled

    def joint_angles(self) -> np.ndarray:
        angles = self._arm.joint_angles()
        self._joint_states(angles)
        return angles

    def _joint_states(self, angles: np.ndarray) -> None:
        t = self._arm.time_ns
        self._rec.write(names.JOINT_STATES, convert.joint_state_to_msg(
            self._arm.joint_names, angles, self._arm.joint_velocities(), t), t, STATE)


class RecordingObserver:
    """An Observer that also records the hand pixels it saw, and some camera frames."""

    def __init__(self, observer: Observer, recorder: _Recorder, frame_every: int = 0) -> None:
        self._observer = observer
        self._rec = recorder
        self.frame_every = frame_every
        self._calls = 0

    def observe(self, arm: Arm, obj: str) -> np.ndarray | None:
        if self._calls == 0:
            self._calibration(arm)
        if self.frame_every and self._calls % self.frame_every == 0:
            for cam in arm.camera_names:
                self._rec.write(names.image_raw(cam), convert.image_to_msg(
                    arm.render(cam), arm.time_ns, names.optical_frame(cam)), arm.time_ns, IMAGE)
        self._calls += 1
        r = self._observer.observe(arm, obj)
        if r is not None:
            cams = [arm.camera(c) for c in arm.camera_names]
            uv = denormalize_pixels(r, [(c.width, c.height) for c in cams])
            for cam, pixel in zip(arm.camera_names, uv):
                self._rec.write(names.pixel_point(cam, obj), convert.point_to_msg(
                    pixel, arm.time_ns, names.optical_frame(cam)), arm.time_ns, STATE)
        return r

    def _calibration(self, arm: Arm) -> None:
        for name in arm.camera_names:
            cam = arm.camera(name)
            frame = names.optical_frame(name)
            self._rec.write(names.camera_info(name), convert.camera_info_to_msg(
                cam.k, cam.width, cam.height, arm.time_ns, frame), arm.time_ns, IMAGE)
            self._rec.write(names.camera_pose(name), convert.pose_to_msg(
                cam.position, cam.rotation, arm.time_ns, names.WORLD_FRAME), arm.time_ns, LATCHED)


def record_babbling(arm: Arm, smap: SensoryMotorMap, observer: Observer, steps: int,
                    rng: np.random.Generator, bag: str | Path, *, storage: str = 'sqlite3',
                    frame_every: int = 0,
                    progress: bool = True) -> tuple[BabbleResult, dict[str, int]]:
    """Babble `steps` movements (training `smap` online) and write the bag `bag`.

    Returns babble's result and the message count per topic. The bag appears only when
    complete (`BagWriter`).
    """
    with BagWriter(bag, storage) as writer:
        rec = _Recorder(writer)
        result = babble(RecordingArm(arm, rec), smap,  # type: ignore[arg-type]
                        RecordingObserver(observer, rec, frame_every), steps, rng,
                        progress=progress)
    return result, rec.counts
