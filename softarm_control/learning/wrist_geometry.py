"""gamma (paper eq. 5) from what the controller sees: marker pixels, camera calibration, encoders.

The sign of gamma is the wrist's rotation direction, so it needs the wrist joint's axis. That
comes from the arm's kinematic model (the MJCF file, `mujoco.mj_kinematics`) evaluated at the
encoder angles, as a real robot's controller would use its known kinematics; no simulator
ground truth is read.

- One camera (the planar arm's overhead view): gamma is the signed angle in the image, in
  pixel units (the normalized r scales u and v differently, which would bend angles). As
  (u, v, z_opt) is a right-handed frame (z_opt the optical axis), a positive wrist rotation
  about `axis` is counter-clockwise in (u, v) when axis . z_opt > 0 and clockwise otherwise:
  that sign is eq. 5's "negative rotation of the wrist".
- Two or more cameras: target, wrist and hand are triangulated (`softarm_control.vision.stereo`) and
  gamma is the 3-D angle signed by (r_hand x r_target) . axis.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from softarm_control.learning.cerebellum import signed_wrist_angle
from softarm_control.vision.observation import denormalize_pixels
from softarm_control.vision.stereo import CalibratedCamera, triangulate


def default_wrist_joint(joint_names: Sequence[str]) -> str:
    """The first joint named `wrist*` (planar, limb3d: `wrist`; softarm: `wrist_pitch`)."""
    for name in joint_names:
        if name.startswith('wrist'):
            return name
    raise ValueError(f'no wrist joint among {list(joint_names)}; configure wrist_joint')


class WristAxisModel:
    """The wrist joint axis (3,) in `world` for given encoder angles, from the MJCF model."""

    def __init__(self, model_file: str | Path, joint_names: Sequence[str],
                 wrist_joint: str = '') -> None:
        # imported here, not at the top: the cerebellar_corrector node imports this module,
        # and only a practice loads the model (mujoco was 0.6 s of the node's start-up)
        import mujoco
        self._kinematics = mujoco.mj_kinematics
        self.model = mujoco.MjModel.from_xml_path(str(model_file))
        self.data = mujoco.MjData(self.model)
        self.joint_names = tuple(joint_names)
        try:
            self._qadr = np.array([self.model.jnt_qposadr[self.model.joint(n).id]
                                   for n in self.joint_names])
            self._wrist = self.model.joint(wrist_joint or default_wrist_joint(joint_names)).id
        except KeyError as exc:
            raise ValueError(f'{model_file}: {exc}') from None

    def axis(self, joint_angles: np.ndarray) -> np.ndarray:
        q = np.asarray(joint_angles, dtype=np.float64)
        if q.shape != (len(self.joint_names),):
            raise ValueError(f'joint angles: expected shape ({len(self.joint_names)},), '
                             f'got {q.shape}')
        self.data.qpos[self._qadr] = q
        self._kinematics(self.model, self.data)
        return self.data.xaxis[self._wrist].copy()


class WristGeometry:
    """gamma from observations r (2 * n_cameras,) of target, wrist and hand."""

    def __init__(self, cameras: Sequence[CalibratedCamera], sizes: Sequence[tuple[int, int]],
                 axis_model: WristAxisModel) -> None:
        if len(cameras) != len(sizes) or not cameras:
            raise ValueError('one image size per camera, and at least one camera')
        self.cameras = list(cameras)
        self.sizes = list(sizes)
        self.axis_model = axis_model

    @classmethod
    def for_arm(cls, arm, model_file: str | Path, wrist_joint: str = '') -> WristGeometry:
        """From an Arm's camera models (calibration) and its kinematic model file."""
        cams, sizes = [], []
        for name in arm.camera_names:
            c = arm.camera(name)
            cams.append(CalibratedCamera(k=c.k, position=c.position, rotation=c.rotation))
            sizes.append((c.width, c.height))
        return cls(cams, sizes, WristAxisModel(model_file, arm.joint_names, wrist_joint))

    def world_point(self, r: np.ndarray) -> np.ndarray | None:
        """(3,) world position triangulated from r (2 * n_cameras,), None with one camera or
        a degenerate geometry."""
        if len(self.cameras) < 2:
            return None
        tri = triangulate(self.cameras, list(denormalize_pixels(r, self.sizes)))
        return None if tri is None else tri.point

    def gamma(self, r_target: np.ndarray, r_wrist: np.ndarray, r_hand: np.ndarray,
              joint_angles: np.ndarray) -> float:
        axis = self.axis_model.axis(joint_angles)
        px = [denormalize_pixels(r, self.sizes) for r in (r_target, r_wrist, r_hand)]
        if len(self.cameras) == 1:
            z_opt = self.cameras[0].rotation[:, 2]
            direction = 1.0 if float(axis @ z_opt) >= 0.0 else -1.0
            return signed_wrist_angle(px[0][0], px[1][0], px[2][0], axis=direction)
        points = [self.world_point(r) for r in (r_target, r_wrist, r_hand)]
        if any(p is None for p in points):
            return 0.0  # no 3-D point: no preferred rotation (as gamma's degenerate case)
        return signed_wrist_angle(points[0], points[1], points[2], axis=axis)
