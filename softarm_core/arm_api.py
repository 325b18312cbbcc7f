"""The arm API every experiment, node and emulator talks to (pure Python, no rclpy).

One interface for the three simulated arms (`planar`, `limb3d`, `softarm`); the real arm is
reached through the servo bridge instead. `softarm_sim.arms.make_arm(name, config)` builds one.

Conventions
- Motor vectors are normalized, shape (m,), each in [0, 1] (paper eq. 3). For the position
  servo arms (`planar`, `limb3d`) component i maps linearly onto joint i's range; for the
  `softarm`, component i is the agonist share of DOF i's muscle pair at the configured
  stiffness (`softarm_msgs.convert.motor_to_pressures`).
- Angles in rad, positions in m in the `world` frame (z up), pressures in kPa gauge,
  time in integer nanoseconds of simulated time.
- Objects with markers: `hand` (tip), `wrist`, `target`.
- Cameras: pinhole intrinsics K (3, 3) for the configured width x height; extrinsics as the
  pose of the camera's *optical* frame in `world` (x right, y down, z forward, the OpenCV and
  ROS optical convention), so `pixel ~ K @ R.T @ (p_world - t)`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class CameraModel:
    """A pinhole camera: intrinsics and the optical frame's pose in `world`."""

    name: str
    width: int
    height: int
    k: np.ndarray          # (3, 3)
    position: np.ndarray   # (3,) optical centre in world, m
    rotation: np.ndarray   # (3, 3) columns = optical x, y, z axes in world

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """points: (N, 3) world -> (pixels (N, 2) as (u, v), in_front (N,) bool)."""
        cam = (np.asarray(points, dtype=np.float64) - self.position) @ self.rotation
        in_front = cam[:, 2] > 1e-9
        z = np.where(in_front, cam[:, 2], 1.0)
        uv = (cam[:, :2] / z[:, None]) * np.array([self.k[0, 0], self.k[1, 1]]) \
            + np.array([self.k[0, 2], self.k[1, 2]])
        return uv, in_front

    def visible(self, uv: np.ndarray, in_front: np.ndarray) -> np.ndarray:
        """(N,) bool: in front of the camera and inside the image."""
        return in_front & (uv[:, 0] >= 0) & (uv[:, 0] <= self.width - 1) \
            & (uv[:, 1] >= 0) & (uv[:, 1] <= self.height - 1)


class Arm(Protocol):
    """A simulated arm. Deterministic for a given seed."""

    name: str                     # 'planar' | 'limb3d' | 'softarm'
    joint_names: tuple[str, ...]  # encoder order, length m
    camera_names: tuple[str, ...]

    @property
    def n_motors(self) -> int: ...

    @property
    def time_ns(self) -> int: ...

    def reset(self, seed: int | None = None) -> None: ...

    def apply_motor(self, motor: np.ndarray) -> None:
        """Set the goal: motor (m,) in [0, 1]; out of range raises ValueError."""

    def apply_pressures(self, pressures_kpa: np.ndarray) -> None:
        """softarm only: (m, 2) agonist/antagonist kPa, validated against the model's limits."""

    def step(self, n: int = 1) -> None:
        """Advance physics n steps of the model's timestep."""

    def settle(self, vel_threshold: float | None = None, timeout_s: float | None = None) -> bool:
        """Step until all joint speeds < threshold (rad/s) or simulated timeout; True if settled."""

    def joint_angles(self) -> np.ndarray:
        """(m,) encoder reading, rad (with the model's encoder noise and quantization)."""

    def joint_velocities(self) -> np.ndarray:
        """(m,) rad/s."""

    def marker_positions(self) -> dict[str, np.ndarray]:
        """{'hand', 'wrist', 'target'} -> (3,) ground-truth world positions, m."""

    def place_target(self, position: np.ndarray) -> None: ...

    def camera(self, name: str) -> CameraModel: ...

    def render(self, name: str) -> np.ndarray:
        """(H, W, 3) uint8 RGB frame from camera `name` (headless EGL)."""
