"""Emulated cameras for the emulated drive: MuJoCo renderings of the arm behind the drive.

The drive emulator (`softarm_sim.drive_emulator`) owns the physics; a camera is another
process (like a real camera beside a real arm), so the emulator shares the scene's state
through a small file, the *scene file*: `SceneWriter` rewrites it atomically (write a
temporary file, `os.replace`) at a fixed wall-clock rate, and an `EmulatedCamera` in the
camera process reads the newest state and renders its camera of the arm's own MJCF model.
The file carries the exact simulated state (no encoder noise), so what the cameras see is
the arm as it is, as with a real camera; it is also the ground truth a test or an emulated
experiment may compare the camera-scored figures with (`scene_markers`).

Scene file layout (little-endian): magic b'SASC', u32 version, i64 time_ns, u32 nq,
u32 nmocap, then float64 qpos (nq,), mocap_pos (nmocap, 3), mocap_quat (nmocap, 4).
"""

from __future__ import annotations

import os
import struct
from pathlib import Path

import mujoco
import numpy as np

from softarm_sim.arms import MARKER_GEOMS, TARGET_BODY, model_path
from softarm_sim.cameras import SceneRenderer, Snapshot, camera_model, camera_names

_MAGIC = b'SASC'
_VERSION = 1
_HEAD = struct.Struct('<4sIqII')


class SceneFileError(ValueError):
    """The scene file is missing, truncated or of another model; the text says which."""


def encode_snapshot(snapshot: Snapshot) -> bytes:
    nq, nmocap = len(snapshot.qpos), len(snapshot.mocap_pos)
    return _HEAD.pack(_MAGIC, _VERSION, int(snapshot.time_ns), nq, nmocap) + \
        np.ascontiguousarray(snapshot.qpos, '<f8').tobytes() + \
        np.ascontiguousarray(snapshot.mocap_pos, '<f8').tobytes() + \
        np.ascontiguousarray(snapshot.mocap_quat, '<f8').tobytes()


def decode_snapshot(raw: bytes, where: str = 'scene') -> Snapshot:
    if len(raw) < _HEAD.size:
        raise SceneFileError(f'{where}: {len(raw)} bytes, shorter than the header')
    magic, version, time_ns, nq, nmocap = _HEAD.unpack_from(raw)
    if magic != _MAGIC or version != _VERSION:
        raise SceneFileError(f'{where}: not a scene file (magic {magic!r}, version {version})')
    n = nq + 7 * nmocap
    if len(raw) != _HEAD.size + 8 * n:
        raise SceneFileError(f'{where}: {len(raw)} bytes, expected {_HEAD.size + 8 * n}')
    v = np.frombuffer(raw, '<f8', n, _HEAD.size).astype(np.float64)
    return Snapshot(v[:nq].copy(), v[nq:nq + 3 * nmocap].reshape(nmocap, 3).copy(),
                    v[nq + 3 * nmocap:].reshape(nmocap, 4).copy(), int(time_ns))


class SceneWriter:
    """Rewrites the scene file with a model's state, at most `rate_hz` times per wall second."""

    def __init__(self, path: str | Path, rate_hz: float = 100.0) -> None:
        if not rate_hz > 0:
            raise ValueError(f'scene rate_hz {rate_hz} must be > 0')
        self.path = Path(path)
        self.period_s = 1.0 / rate_hz
        self._next = -np.inf
        self._tmp = self.path.with_name(f'.{self.path.name}.{os.getpid()}.tmp')
        self.writes = 0

    def maybe_write(self, data: mujoco.MjData, time_ns: int, now: float) -> bool:
        """Write if a period passed since the last write (`now`: monotonic s)."""
        if now < self._next:
            return False
        self.write(Snapshot.of(data, time_ns))
        self._next += self.period_s
        if self._next <= now:   # fell behind (or the first write): no burst to catch up
            self._next = now + self.period_s
        return True

    def write(self, snapshot: Snapshot) -> None:
        self._tmp.write_bytes(encode_snapshot(snapshot))
        os.replace(self._tmp, self.path)   # readers see the old or the new state, whole
        self.writes += 1

    def remove(self) -> None:
        for p in (self.path, self._tmp):
            if p.exists():
                p.unlink()


def read_scene(path: str | Path) -> Snapshot:
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise SceneFileError(f'{path}: no scene file (is `softarm emulate-drive --scene` '
                             'running?)') from None
    return decode_snapshot(raw, str(path))


class EmulatedCamera:
    """Camera `camera` of arm `arm`'s model, rendering the scene file's newest state.

    Use from one thread (it owns a GL context). `read()` -> ((H, W, 3) uint8 RGB, the
    snapshot rendered).
    """

    def __init__(self, arm: str, camera: str, scene: str | Path, width: int, height: int) -> None:
        path = model_path(arm)
        if not path.is_file():
            raise ValueError(f'no MuJoCo model for arm {arm!r} ({path.name})')
        self.model = mujoco.MjModel.from_xml_path(str(path))
        if camera not in camera_names(self.model):
            raise ValueError(f'arm {arm!r} has no camera {camera!r} '
                             f'(cameras: {list(camera_names(self.model))})')
        self.camera, self.scene, self.width, self.height = camera, Path(scene), width, height
        self._renderer = SceneRenderer(self.model)

    def read(self) -> tuple[np.ndarray, Snapshot]:
        snapshot = read_scene(self.scene)
        if len(snapshot.qpos) != self.model.nq or len(snapshot.mocap_pos) != self.model.nmocap:
            raise SceneFileError(f'{self.scene}: state of another model '
                                 f'(nq {len(snapshot.qpos)}, expected {self.model.nq})')
        return self._renderer.render(snapshot, self.camera, self.width, self.height), snapshot

    def close(self) -> None:
        self._renderer.close()


def scene_markers(model: mujoco.MjModel, snapshot: Snapshot) -> dict[str, np.ndarray]:
    """Ground-truth marker positions (3,) m of a snapshot: hand, wrist, target."""
    data = mujoco.MjData(model)
    data.qpos[:] = snapshot.qpos
    data.mocap_pos[:] = snapshot.mocap_pos
    data.mocap_quat[:] = snapshot.mocap_quat
    mujoco.mj_kinematics(model, data)
    out = {k: data.geom_xpos[model.geom(g).id].copy() for k, g in MARKER_GEOMS.items()}
    out['target'] = data.mocap_pos[int(model.body(TARGET_BODY).mocapid[0])].copy()
    return out


def true_camera(arm: str, camera: str, width: int, height: int):
    """The exact CameraModel of a model camera: for tests of the calibration only."""
    model = mujoco.MjModel.from_xml_path(str(model_path(arm)))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return camera_model(model, data, camera, width, height)
