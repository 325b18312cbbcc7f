"""A printed chessboard in an arm's MuJoCo scene, and the images a person calibrating the
emulated cameras would take of it (pure MuJoCo; no OpenCV, no rclpy).

The board is a mocap body added to the arm's model (`mujoco.MjSpec`): a white plate with a
one-square margin and (cols + 1) x (rows + 1) squares, the square beyond inner corner 0 black
(and the one beyond the last corner white: that is what fixes the board's orientation).
Board frame (OpenCV's object frame): origin at inner corner 0, x along the `cols` corners,
y along the `rows` corners, z into the board, so the printed face looks along -z. Colours are
emissive (no shading), as a matte print under even light.

`intrinsic_views` holds the board in front of one camera at varied distances, positions in
the image and tilts, as a person waving the board would (placing it needs to know roughly
where the camera looks, nothing of its matrices); `reference_pose` is where the board lies
for the extrinsics, at a pose in the arm's frame the person measured. The calibration itself
(`softarm_control.vision.board_calibration`) sees only the rendered images and that pose.
"""

from __future__ import annotations

import mujoco
import numpy as np

from softarm_core.board import Board
from softarm_sim.arms import model_path
from softarm_sim.cameras import camera_names

BOARD_BODY = 'calibration_board'


def rotation_to_quat(r: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=np.float64).ravel())
    return q


def look_rotation(normal_towards_viewer: np.ndarray, up: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """(3, 3) board rotation whose printed face (-z) faces along `normal_towards_viewer`,
    with its y axis (rows) pointing down as seen by that viewer."""
    z = -np.asarray(normal_towards_viewer, dtype=np.float64)
    z /= np.linalg.norm(z)
    x = np.cross(-up, z)
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


class BoardScene:
    """The arm's model with the board in it; renders it from the model's cameras.

    Use from one thread (it owns GL contexts).
    """

    def __init__(self, arm: str, board: Board, width: int = 640, height: int = 480) -> None:
        board.validate()
        self.board, self.width, self.height = board, width, height
        spec = mujoco.MjSpec.from_file(str(model_path(arm)))
        white = spec.add_material(name='board_white')
        white.rgba, white.emission, white.specular = [1, 1, 1, 1], 1.0, 0.0
        black = spec.add_material(name='board_black')
        black.rgba, black.emission, black.specular = [0, 0, 0, 1], 0.0, 0.0
        body = spec.worldbody.add_body(name=BOARD_BODY, mocap=True, pos=[0, 0, -5])
        s, t = board.square_m, 0.0002
        w, h = board.size_m
        plate = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, material='board_white',
                              size=[w / 2 + s, h / 2 + s, 0.002],
                              pos=[(board.cols - 1) * s / 2, (board.rows - 1) * s / 2, 2 * t + 0.002])
        for g in [plate]:
            g.contype = g.conaffinity = 0
        for i in range(board.cols + 1):
            for j in range(board.rows + 1):
                if (i + j) % 2:
                    continue
                g = body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, material='board_black',
                                  size=[s / 2, s / 2, t], pos=[(i - 0.5) * s, (j - 0.5) * s, t])
                g.contype = g.conaffinity = 0
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._mocap = int(self.model.body(BOARD_BODY).mocapid[0])
        self.camera_names = camera_names(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key('home').id)
        mujoco.mj_forward(self.model, self.data)
        self._renderer = mujoco.Renderer(self.model, height=height, width=width)

    def place(self, rotation: np.ndarray, position: np.ndarray) -> None:
        """Board frame in world: rotation (3, 3) columns = board axes, position (3,) m."""
        self.data.mocap_pos[self._mocap] = position
        self.data.mocap_quat[self._mocap] = rotation_to_quat(rotation)
        mujoco.mj_forward(self.model, self.data)

    def render(self, camera: str) -> np.ndarray:
        """(H, W, 3) uint8 RGB."""
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render()

    def camera_view(self, camera: str) -> tuple[np.ndarray, np.ndarray]:
        """Where a person sees the camera sit and look: position (3,), unit forward (3,)."""
        cid = self.model.camera(camera).id
        return self.data.cam_xpos[cid].copy(), -self.data.cam_xmat[cid].reshape(3, 3)[:, 2]

    def intrinsic_views(self, camera: str, n: int, rng: np.random.Generator,
                        distance_m: tuple[float, float] = (1.0, 1.8),
                        tilt_deg: float = 45.0) -> list[np.ndarray]:
        """n images of the board held in front of `camera`: random distance, off-centre
        position (within the view) and tilt about both board axes."""
        pos, fwd = self.camera_view(camera)
        up = np.array([0.0, 0.0, 1.0])
        right = np.cross(fwd, up)
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        images = []
        for _ in range(n):
            d = rng.uniform(*distance_m)
            off = rng.uniform(-0.3, 0.3, 2) * d * [1.0, 0.7]   # spread over the image
            centre = pos + d * fwd + off[0] * right + off[1] * down
            r = look_rotation(pos - centre)
            ax, ay = np.deg2rad(rng.uniform(-tilt_deg, tilt_deg, 2))
            r = r @ _rot_x(ax) @ _rot_y(ay)
            self.place(r, centre - r @ self.board.centre)
            images.append(self.render(camera))
        return images

    def reference_pose(self, centre: np.ndarray, towards: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rotation (3, 3), origin (3,)) of the board centred at `centre` facing `towards`."""
        r = look_rotation(np.asarray(towards, dtype=np.float64) - centre)
        return r, np.asarray(centre, dtype=np.float64) - r @ self.board.centre

    def close(self) -> None:
        self._renderer.close()


def _rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])
