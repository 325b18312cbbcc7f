"""The simulated arms behind the `Arm` protocol (`softarm_core.arm_api`), built by `make_arm`.

Arms (MJCF files in `softarm_sim/models/`, loaded by path):

- `planar`: 3 hinge joints in the horizontal plane, `shoulder`, `elbow`, `wrist` (encoder and
  motor order proximal to distal), position servos; camera `overhead`.
- `limb3d`: 3 segments in 3-D, 4 DOF `shoulder_yaw`, `shoulder_pitch`, `elbow`, `wrist`,
  position servos under gravity; cameras `left`, `right`.
- `softarm`: the SoftArm, 5 DOF `shoulder_yaw`, `shoulder_pitch`, `elbow`, `wrist_pitch`,
  `wrist_roll`, each driven by an agonist/antagonist pair of McKibben muscles
  (`softarm_sim.muscle`), torques applied every physics step; cameras `left`, `right`.

Motor vectors: for the servo arms component i maps linearly onto joint i's range
(0 -> lower limit, 1 -> upper limit); for the softarm it is the agonist share at the
configured co-contraction (`softarm_msgs.convert.motor_to_pressures`).

Markers: pure, saturated, emissive colours without specular, on a scene with no colour at
all (links light grey, floor grey, background black: saturation 0 everywhere else).

| object | geom(s)                      | RGB         | HSV of the rendered marker (OpenCV: H 0-179, S, V 0-255) |
|--------|------------------------------|-------------|------------------------------------------------------------|
| target | ring around body `target`    | (255, 0, 0) | H 0, S 255, V >= 250 (edge pixels blend towards the grey)  |
| hand   | sphere `hand_marker`         | (0, 255, 0) | H 60, S 255, V >= 250                                     |
| wrist  | sphere `wrist_marker`        | (0, 0, 255) | H 120, S 255, V >= 250                                    |

Measured over random postures of all three arms (interior pixels by segmentation); a
detector threshold of |H - H0| <= 10, S >= 150, V >= 100 keeps the anti-aliased rim and
nothing else (test/unit/sim/test_cameras.py checks it). The target is a red ring
(radius 4.5 cm in the arm's plane for `planar`, 5 cm facing the cameras for the 3-D arms)
around the target point, so the hand marker (radius 2 / 2.2 cm) stays whole inside it when
the hand is at or near the target; its pixel centroid is the target's projection to about
0.1 px (test/unit/vision/test_markers_near_target.py).
Ground truth: `hand` and `wrist` are the marker sphere centres, `target` the ring centre.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from softarm_core.arm_api import Arm, CameraModel
from softarm_core.arms import ARMS, pressure_driven
from softarm_core.config import ConfigError, from_params, load_node_params, require_positive
from softarm_core.paths import arm_config
from softarm_msgs.convert import CHAMBERS, check_unit_interval, finite_array, motor_to_pressures
from softarm_msgs.errors import MessageError
from softarm_sim.cameras import SceneRenderer, camera_model, camera_names
from softarm_sim.muscle import MusclePairs, PairGeometry, PneumaticsConfig

MARKER_GEOMS = {'hand': 'hand_marker', 'wrist': 'wrist_marker'}
TARGET_BODY = 'target'
NODE_NAME = 'softarm_sim'
MODELS_DIR = Path(__file__).resolve().parent / 'models'   # MJCF, package data


@dataclass
class ArmConfig:
    """Options of a simulated arm (YAML: section `softarm_sim`, keys `model.<field>`)."""

    seed: int = 0                      # encoder noise stream; reset(None) restarts it
    camera_width: int = 640            # px
    camera_height: int = 480           # px
    settle_velocity: float = 0.02      # rad/s: settled when every joint is slower ...
    settle_hold_s: float = 0.1         # ... for this long (simulated s)
    settle_timeout_s: float = 3.0      # simulated s
    encoder_noise_rad: float | None = None       # std of encoder noise; None: the arm's default
    encoder_resolution_rad: float | None = None  # quantization step, 0 = none; None: the arm's
    pneumatics: PneumaticsConfig = field(default_factory=PneumaticsConfig)  # softarm only

    def validate(self) -> None:
        if self.camera_width <= 0 or self.camera_height <= 0:
            raise ConfigError(f'model.camera_width/height: {self.camera_width}x'
                              f'{self.camera_height} must be positive')
        if self.camera_width > 1280 or self.camera_height > 960:
            raise ConfigError('model.camera_width/height: at most 1280x960 (offscreen buffer)')
        require_positive(self, ('settle_velocity', 'settle_hold_s', 'settle_timeout_s'), 'model.')
        for key in ('encoder_noise_rad', 'encoder_resolution_rad'):
            value = getattr(self, key)
            if value is not None and value < 0:
                raise ConfigError(f'model.{key}: {value} must be >= 0')


def load_arm_config(arm: str, path: str | Path | None = None) -> ArmConfig:
    """The ArmConfig of `arm` from its parameter file (config/<arm>.yaml by default)."""
    params = load_node_params(path or arm_config(arm), NODE_NAME)
    return from_params(ArmConfig, params, prefix='model.', strict=False,
                       where=f'{path or arm_config(arm)}: {NODE_NAME}')


def model_path(arm: str) -> Path:
    return MODELS_DIR / f'{arm}.xml'


class MujocoArm:
    """What all the simulated arms share: model, state, markers, cameras, rendering.

    Subclasses set the actuation: `_actuate(motor)` and `_advance(n)`.
    """

    name: str
    default_encoder_noise_rad = 0.0
    default_encoder_resolution_rad = 0.0

    def __init__(self, name: str, config: ArmConfig | None = None) -> None:
        self.name = name
        self.config = config or ArmConfig()
        self.model = mujoco.MjModel.from_xml_path(str(model_path(name)))
        self.data = mujoco.MjData(self.model)
        m = self.model
        joint_ids = [int(m.actuator_trnid[i, 0]) for i in range(m.nu)]
        self.joint_names: tuple[str, ...] = tuple(m.joint(j).name for j in joint_ids)
        self.camera_names: tuple[str, ...] = camera_names(m)
        self._qadr = np.array([m.jnt_qposadr[j] for j in joint_ids])
        self._dadr = np.array([m.jnt_dofadr[j] for j in joint_ids])
        self.joint_range = np.array([m.jnt_range[j] for j in joint_ids])  # (m, 2) rad
        self._marker_geoms = {k: m.geom(g).id for k, g in MARKER_GEOMS.items()}
        self._target_mocap = int(m.body(TARGET_BODY).mocapid[0])
        self._target_home = m.body_pos[m.body(TARGET_BODY).id].copy()
        self._home_key = m.key('home').id
        self._dt_ns = int(round(m.opt.timestep * 1e9))
        cfg = self.config
        self._noise = self.default_encoder_noise_rad if cfg.encoder_noise_rad is None \
            else cfg.encoder_noise_rad
        self._resolution = self.default_encoder_resolution_rad \
            if cfg.encoder_resolution_rad is None else cfg.encoder_resolution_rad
        self._renderer: SceneRenderer | None = None
        self._steps = 0
        self._rng = np.random.default_rng(cfg.seed)
        self.reset()

    # --- protocol ------------------------------------------------------------------------

    @property
    def n_motors(self) -> int:
        return len(self.joint_names)

    @property
    def time_ns(self) -> int:
        return self._steps * self._dt_ns

    @property
    def timestep_ns(self) -> int:
        return self._dt_ns

    def reset(self, seed: int | None = None) -> None:
        """Home posture, target at its home point, time 0; seed None = the configured seed."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._home_key)
        self.data.mocap_pos[self._target_mocap] = self._target_home
        self._rng = np.random.default_rng(self.config.seed if seed is None else seed)
        self._steps = 0
        self._reset_actuation()
        mujoco.mj_forward(self.model, self.data)

    def apply_motor(self, motor: np.ndarray) -> None:
        v = finite_array('motor', motor, (self.n_motors,))
        check_unit_interval('motor', v)
        self._actuate(v)

    def apply_pressures(self, pressures_kpa: np.ndarray) -> None:
        raise MessageError(f'arm {self.name!r} has position servos: command it with a motor '
                           'vector (joint_command), not pressures')

    def step(self, n: int = 1) -> None:
        if n < 1:
            return
        self._advance(int(n))
        self._steps += int(n)
        # mj_step leaves positions of the state before its last integration: refresh them.
        mujoco.mj_kinematics(self.model, self.data)

    def settle(self, vel_threshold: float | None = None, timeout_s: float | None = None) -> bool:
        """Step until every joint is slower than the threshold for `settle_hold_s` (and the
        actuators have reached their commands), or `timeout_s` of simulated time passed."""
        threshold = self.config.settle_velocity if vel_threshold is None else vel_threshold
        timeout = self.config.settle_timeout_s if timeout_s is None else timeout_s
        dt = self.model.opt.timestep
        chunk = max(1, int(round(0.01 / dt)))            # check every 10 ms
        hold_chunks = max(1, int(np.ceil(self.config.settle_hold_s / (chunk * dt))))
        still = 0
        for _ in range(int(np.ceil(timeout / (chunk * dt)))):
            self.step(chunk)
            still = still + 1 if self.is_still(threshold) else 0
            if still >= hold_chunks:
                return True
        return False

    def is_still(self, vel_threshold: float | None = None) -> bool:
        """Every joint slower than the threshold (default `settle_velocity`) now, and the
        actuators at their commands: one sample of the settle criterion."""
        threshold = self.config.settle_velocity if vel_threshold is None else vel_threshold
        return bool(np.all(np.abs(self.data.qvel[self._dadr]) < threshold)) \
            and self._actuation_settled()

    def joint_angles(self) -> np.ndarray:
        q = self.data.qpos[self._qadr].copy()
        if self._noise > 0:
            q += self._rng.normal(0.0, self._noise, q.shape)
        if self._resolution > 0:
            q = np.round(q / self._resolution) * self._resolution
        return q

    def true_joint_angles(self) -> np.ndarray:
        """(m,) rad without encoder noise: for tests and scoring only."""
        return self.data.qpos[self._qadr].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._dadr].copy()

    def joint_efforts(self) -> np.ndarray:
        """(m,) N m the actuators apply (servo torque, or the muscle pair's torque)."""
        return self.data.actuator_force.copy()

    def marker_positions(self) -> dict[str, np.ndarray]:
        out = {k: self.data.geom_xpos[g].copy() for k, g in self._marker_geoms.items()}
        out['target'] = self.data.mocap_pos[self._target_mocap].copy()
        return out

    def place_target(self, position: np.ndarray) -> None:
        p = finite_array('target position', position, (3,))
        self.data.mocap_pos[self._target_mocap] = p
        mujoco.mj_kinematics(self.model, self.data)

    def camera(self, name: str) -> CameraModel:
        self._check_camera(name)
        return camera_model(self.model, self.data, name,
                            self.config.camera_width, self.config.camera_height)

    def render(self, name: str) -> np.ndarray:
        self._check_camera(name)
        if self._renderer is None:
            self._renderer = SceneRenderer(self.model)
        mujoco.mj_camlight(self.model, self.data)
        return self._renderer.render_data(self.data, name, self.config.camera_width,
                                          self.config.camera_height)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- for subclasses ----------------------------------------------------------------

    def _check_camera(self, name: str) -> None:
        if name not in self.camera_names:
            raise ValueError(f'arm {self.name!r} has no camera {name!r} '
                             f'(cameras: {list(self.camera_names)})')

    def _reset_actuation(self) -> None:
        pass

    def _actuation_settled(self) -> bool:
        return True

    def _actuate(self, motor: np.ndarray) -> None:
        raise NotImplementedError

    def _advance(self, n: int) -> None:
        raise NotImplementedError


class ServoArm(MujocoArm):
    """Joints set by MuJoCo position servos (`planar`, `limb3d`)."""

    def _actuate(self, motor: np.ndarray) -> None:
        lo, hi = self.model.actuator_ctrlrange[:, 0], self.model.actuator_ctrlrange[:, 1]
        self.data.ctrl[:] = lo + motor * (hi - lo)

    def _advance(self, n: int) -> None:
        mujoco.mj_step(self.model, self.data, nstep=n)


class SoftArm(MujocoArm):
    """The pneumatic SoftArm: each DOF driven by a McKibben pair (`softarm_sim.muscle`).

    Commands are chamber pressures (J, 2) kPa; `apply_motor` maps a motor vector through
    the co-contraction `stiffness_kpa`. Every physics step the muscle torques are computed
    from the current pressures and angles and applied through the MJCF motor actuators.
    """

    default_encoder_noise_rad = 0.001           # optical encoder jitter, rad (std)
    default_encoder_resolution_rad = 2 * np.pi / 4096   # 12-bit encoder

    def __init__(self, name: str, config: ArmConfig | None = None) -> None:
        self._muscles: MusclePairs | None = None
        super().__init__(name, config)

    @property
    def pneumatics(self) -> PneumaticsConfig:
        return self.config.pneumatics

    @property
    def pressures_kpa(self) -> np.ndarray:
        """(J, 2) current chamber pressures, kPa (agonist, antagonist)."""
        return self._muscles_or_build().pressure_kpa.copy()

    @property
    def command_kpa(self) -> np.ndarray:
        return self._muscles_or_build().command_kpa.copy()

    def muscle_pairs(self) -> MusclePairs:
        return self._muscles_or_build()

    def apply_pressures(self, pressures_kpa: np.ndarray) -> None:
        """(J, 2) kPa; wrong shape, NaN/inf or outside [0, max_kpa] raise MessageError."""
        p = finite_array('pressures_kpa', pressures_kpa, (self.n_motors, 2))
        bad = (p < 0.0) | (p > self.pneumatics.max_kpa)
        if bad.any():
            j, c = (int(i) for i in np.argwhere(bad)[0])
            raise MessageError(f'pressures_kpa[{j}, {c}] = {p[j, c]:.6g} kPa is outside '
                               f'[0, max_kpa = {self.pneumatics.max_kpa:g}] '
                               f'({self.joint_names[j]}, {CHAMBERS[c]})')
        self._muscles_or_build().command(p)

    def motor_pressures(self, motor: np.ndarray) -> np.ndarray:
        """(J, 2) kPa the motor vector (J,) maps to at the configured co-contraction."""
        return motor_to_pressures(motor, self.pneumatics.stiffness_kpa, self.pneumatics.max_kpa)

    def _actuate(self, motor: np.ndarray) -> None:
        self.apply_pressures(self.motor_pressures(motor))

    def _muscles_or_build(self) -> MusclePairs:
        if self._muscles is None:
            m = self.model
            geometry = PairGeometry(*(np.array(m.numeric(key).data, dtype=np.float64) for key in (
                'muscle_radius', 'muscle_length', 'pulley_radius', 'pre_contraction',
                'centre_angle')))
            self._muscles = MusclePairs(geometry, self.pneumatics)
        return self._muscles

    def _reset_actuation(self) -> None:
        muscles = self._muscles_or_build()
        muscles.reset(self.motor_pressures(np.full(self.n_motors, 0.5)),
                      self.data.qpos[self._qadr])
        self.data.ctrl[:] = 0.0

    def _actuation_settled(self) -> bool:
        return self._muscles_or_build().pressures_settled()

    def _advance(self, n: int) -> None:
        m, d, muscles = self.model, self.data, self._muscles_or_build()
        dt = m.opt.timestep
        qadr = self._qadr
        for _ in range(n):
            d.ctrl[:] = muscles.torque(d.qpos[qadr], dt)
            mujoco.mj_step(m, d)


def make_arm(name: str, config: ArmConfig | None = None) -> MujocoArm:
    """Build the simulated arm `name` ('planar', 'limb3d', 'softarm'): an `Arm`."""
    if name not in ARMS:
        raise ValueError(f'unknown arm {name!r}; known: {sorted(ARMS)}')
    return (SoftArm if pressure_driven(name) else ServoArm)(name, config)


def all_visible(arm: Arm, points: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
    """(N,) bool: each world point (N, 3) is inside every camera's image, `margin_px` in."""
    ok = np.ones(len(points), dtype=bool)
    for cam_name in arm.camera_names:
        cam = arm.camera(cam_name)
        uv, front = cam.project(points)
        ok &= front & (uv[:, 0] >= margin_px) & (uv[:, 0] <= cam.width - 1 - margin_px) \
            & (uv[:, 1] >= margin_px) & (uv[:, 1] <= cam.height - 1 - margin_px)
    return ok


def reachable_targets(arm: Arm, n: int, rng: np.random.Generator,
                      margin_px: float = 30.0, max_tries: int = 50) -> np.ndarray:
    """(n, 3) hand positions of random motor commands, visible to every camera.

    Drives `arm` (use a scratch arm, not the one under control): each command is applied
    from the home posture and settled. Raises RuntimeError if too few points are visible.
    """
    out: list[np.ndarray] = []
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > max_tries * max(n, 1):
            raise RuntimeError(f'only {len(out)} of {n} random hand positions were visible '
                               f'to every camera of {arm.name!r}')
        arm.reset()
        arm.apply_motor(rng.uniform(0.0, 1.0, arm.n_motors))
        arm.settle()
        hand = arm.marker_positions()['hand']
        if all_visible(arm, hand[None, :], margin_px)[0]:
            out.append(hand)
    return np.array(out).reshape(n, 3)
