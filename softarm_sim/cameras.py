"""MuJoCo cameras as pinhole `CameraModel`s, and headless rendering of model snapshots.

MuJoCo's camera frame looks along its -z axis with y up; the optical frame of the contract
(OpenCV / ROS) has x right, y down, z forward. So R_optical = R_mujoco @ diag(1, -1, -1).
Intrinsics follow from the vertical field of view `fovy` and the image size (square pixels,
principal point at the image centre in pixel-index coordinates, i.e. pixel (0, 0) is the
centre of the top-left pixel): f = (H / 2) / tan(fovy / 2), c = ((W - 1) / 2, (H - 1) / 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from softarm_core.arm_api import CameraModel

_MUJOCO_TO_OPTICAL = np.diag([1.0, -1.0, -1.0])


def intrinsics(fovy_deg: float, width: int, height: int) -> np.ndarray:
    """(3, 3) pinhole K of a MuJoCo camera with vertical field of view `fovy_deg`."""
    f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2.0)
    return np.array([[f, 0.0, (width - 1) / 2.0],
                     [0.0, f, (height - 1) / 2.0],
                     [0.0, 0.0, 1.0]])


def camera_model(model: mujoco.MjModel, data: mujoco.MjData, name: str,
                 width: int, height: int) -> CameraModel:
    """The camera `name` of a forwarded `data` as a CameraModel of size width x height."""
    cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    if cam_id < 0:
        raise ValueError(f'no camera {name!r} in model {model_name(model)!r}')
    rotation = data.cam_xmat[cam_id].reshape(3, 3) @ _MUJOCO_TO_OPTICAL
    return CameraModel(name=name, width=width, height=height,
                       k=intrinsics(float(model.cam_fovy[cam_id]), width, height),
                       position=data.cam_xpos[cam_id].copy(), rotation=rotation)


def model_name(model: mujoco.MjModel) -> str:
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MODEL, 0) or '?'


def camera_names(model: mujoco.MjModel) -> tuple[str, ...]:
    return tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam))


@dataclass(frozen=True)
class Snapshot:
    """The part of a simulation state that rendering needs (copied, so physics can go on)."""

    qpos: np.ndarray       # (nq,)
    mocap_pos: np.ndarray  # (nmocap, 3)
    mocap_quat: np.ndarray  # (nmocap, 4)
    time_ns: int

    @staticmethod
    def of(data: mujoco.MjData, time_ns: int) -> Snapshot:
        return Snapshot(data.qpos.copy(), data.mocap_pos.copy(), data.mocap_quat.copy(), time_ns)


def _sized_renderer(model: mujoco.MjModel, width: int, height: int) -> mujoco.Renderer:
    """A Renderer whose offscreen buffer is the image's own size. The model's `offwidth` x
    `offheight` (1280 x 960, room for the largest image) would otherwise be allocated,
    multisampled and cleared for every frame however small the image: the same pixels,
    about 15 % more time per 640 x 480 frame on the software renderer."""
    vis = model.vis.global_
    saved = vis.offwidth, vis.offheight
    vis.offwidth, vis.offheight = width, height   # read when the GL context is made
    try:
        return mujoco.Renderer(model, height=height, width=width)
    finally:
        vis.offwidth, vis.offheight = saved


class SceneRenderer:
    """Renders snapshots of one model headless (EGL), with its own MjData.

    One `mujoco.Renderer` per image size, created on first use and reused (creating one costs
    a GL context). A SceneRenderer must be used from one thread only (its GL contexts are
    made current in the calling thread); give a render thread its own SceneRenderer.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self._model = model
        self._data = mujoco.MjData(model)
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}

    def render(self, snapshot: Snapshot, camera: str, width: int, height: int) -> np.ndarray:
        """(height, width, 3) uint8 RGB of `snapshot` seen from `camera`."""
        self._data.qpos[:] = snapshot.qpos
        self._data.mocap_pos[:] = snapshot.mocap_pos
        self._data.mocap_quat[:] = snapshot.mocap_quat
        mujoco.mj_kinematics(self._model, self._data)
        mujoco.mj_camlight(self._model, self._data)  # cameras aimed at bodies follow them
        return self.render_data(self._data, camera, width, height)

    def render_data(self, data: mujoco.MjData, camera: str, width: int, height: int) -> np.ndarray:
        """(height, width, 3) uint8 RGB of an already forwarded `data`."""
        key = (height, width)
        renderer = self._renderers.get(key)
        if renderer is None:
            renderer = self._renderers[key] = _sized_renderer(self._model, width, height)
        renderer.update_scene(data, camera=camera)
        return renderer.render()

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
