"""The sensory-motor self-organizing feature map (paper eq. 1-4), pure numpy.

A lattice of N neurons (1-, 2- or 3-D, shape configurable). Neuron j holds an input weight
vector w_j over U = [r, Theta] and a motor vector V_j (eq. 3); optionally a local linear map
A_j = dV/dr (Ritter, Martinetz & Schulten 1989) to interpolate between neurons.

Training step (babbling): the arm was sent the random command u (m,) and settled; r (n_r,)
is the visual observation of the hand and Theta (n_theta,) the encoders. Then
    x = [r, theta_weight * Theta]           the input U, Theta scaled into r's units
    s = argmin_j |x - w_j|                  winner (Euclidean)
    h_js = exp(-|c_j - c_s|^2 / 2 sigma(t)^2)    Gaussian on the lattice coordinates c
    w_j += eps(t) h_js (x - w_j)           Kohonen
    V_j += eps(t) h_js (u - V_j)           eq. 4
    A_j += eps_J(t) h_js (u - V_j - A_j d_j) d_j^T / (|d_j|^2 + delta),  d_j = r - w_j^r
eps and sigma decay exponentially from their start to their end value over `steps` steps.

Redundancy (3 joints for a 2-D point, 5 for two stereo points): if a neuron's receptive
field were a region of visual space only, V_j would average every posture that puts the hand
there, and the average of two postures reaching a point generally misses it. Here Theta is
part of the training input, so each receptive field is a region of (r, Theta): a piece of one
posture branch, and V_j converges to the mean command of that piece, a consistent posture.
Reaching picks the winner on the visual part only (the target has no posture), optionally
plus `reach_posture_weight` times the distance to the current posture (prefer a branch near
where the arm is). `theta_weight = 0` gives the classic visual-only map, for comparison.

Array shapes: N neurons, n_r visual dims, n_theta joint angles, m motors, n_u = n_r + n_theta.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from softarm_control.config import ConfigError

MAP_FORMAT = 'softarm_control.sofm'
MAP_VERSION = 1


class MapFileError(ValueError):
    """A map file cannot be used; the text names the file and what is wrong with it."""


@dataclass(frozen=True)
class Schedule:
    """Exponential decay from `start` (t = 0) to `end` (t >= steps - 1)."""

    start: float
    end: float
    steps: int

    def at(self, t: int | np.ndarray) -> float | np.ndarray:
        frac = np.clip(np.asarray(t, dtype=np.float64) / max(self.steps - 1, 1), 0.0, 1.0)
        value = self.start * (self.end / self.start) ** frac
        return float(value) if np.ndim(value) == 0 else value


@dataclass
class MapConfig:
    """Hyper-parameters of the map (the `map.*` keys of the `sofm_controller` section)."""

    lattice: list[int] = field(default_factory=lambda: [20, 20])
    steps: int = 3000               # length of the eps / sigma schedules (babbling steps)
    eps_start: float = 0.5
    eps_end: float = 0.02
    sigma_start: float = 5.0        # lattice units
    sigma_end: float = 0.5
    theta_weight: float = 0.3       # Theta (rad) -> units of r in U; 0 = visual-only map
    reach_posture_weight: float = 0.0
    llm: bool = False               # learn a local Jacobian dV/dr per neuron
    eps_jacobian_start: float = 0.5
    eps_jacobian_end: float = 0.05
    jacobian_delta: float = 1e-4    # regularizes |d|^2 of the normalized LMS step
    seed: int = 0                   # initial weights

    def validate(self) -> None:
        if not 1 <= len(self.lattice) <= 3 or any(int(n) < 1 for n in self.lattice):
            raise ConfigError(f'map.lattice: {list(self.lattice)} must be 1 to 3 sizes >= 1')
        if self.steps < 1:
            raise ConfigError(f'map.steps: {self.steps} must be >= 1')
        for key in ('eps_start', 'eps_end', 'eps_jacobian_start', 'eps_jacobian_end'):
            value = getattr(self, key)
            if not 0.0 < value <= 1.0:
                raise ConfigError(f'map.{key}: {value} must be in (0, 1]')
        for key in ('sigma_start', 'sigma_end', 'jacobian_delta'):
            if not getattr(self, key) > 0.0:
                raise ConfigError(f'map.{key}: {getattr(self, key)} must be > 0')
        for key in ('theta_weight', 'reach_posture_weight'):
            if not getattr(self, key) >= 0.0:
                raise ConfigError(f'map.{key}: {getattr(self, key)} must be >= 0')

    @property
    def n_neurons(self) -> int:
        return int(np.prod(self.lattice))

    @property
    def eps(self) -> Schedule:
        return Schedule(self.eps_start, self.eps_end, self.steps)

    @property
    def sigma(self) -> Schedule:
        return Schedule(self.sigma_start, self.sigma_end, self.steps)

    @property
    def eps_jacobian(self) -> Schedule:
        return Schedule(self.eps_jacobian_start, self.eps_jacobian_end, self.steps)


@dataclass(frozen=True)
class MapDims:
    """What the map is for: the arm and the sizes of r, Theta and V."""

    arm: str
    n_visual: int
    n_joints: int
    n_motors: int

    def __post_init__(self) -> None:
        if min(self.n_visual, self.n_joints, self.n_motors) < 1:
            raise ValueError(f'map dimensions must be >= 1: {self}')


class SensoryMotorMap:
    """The map: weights (N, n_u), motors (N, m), jacobians (N, m, n_r) or None."""

    def __init__(self, config: MapConfig, dims: MapDims) -> None:
        config.validate()
        self.config = config
        self.dims = dims
        self.shape = tuple(int(n) for n in config.lattice)
        n, nr, m = config.n_neurons, dims.n_visual, dims.n_motors
        rng = np.random.default_rng(config.seed)
        # Textbook start: random weights in the unit box of U (r is normalized to [0, 1],
        # scaled Theta is centred on 0) and random motor vectors (paper: "random values").
        self.weights = np.concatenate(
            [rng.uniform(0.0, 1.0, (n, nr)),
             rng.uniform(-0.5, 0.5, (n, dims.n_joints)) * config.theta_weight], axis=1)
        self.motors = rng.uniform(0.0, 1.0, (n, m))
        self.jacobians = np.zeros((n, m, nr)) if config.llm else None
        self.t = 0
        # Per lattice axis, the coordinate of every neuron index along it; the Gaussian is
        # separable, so h is an outer product of per-axis Gaussians (N exps -> sum of sizes).
        self._axes = [np.arange(k, dtype=np.float64) for k in self.shape]

    # --- geometry ----------------------------------------------------------------------------

    @property
    def n_neurons(self) -> int:
        return self.weights.shape[0]

    def lattice_positions(self) -> np.ndarray:
        """(N, d) integer lattice coordinates of each neuron (C order, as the flat index)."""
        return np.stack(np.unravel_index(np.arange(self.n_neurons), self.shape), axis=1)

    def neighbourhood(self, winner: int, sigma: float) -> np.ndarray:
        """h_js, shape (N,): Gaussian of the lattice distance to neuron `winner`."""
        centre = np.unravel_index(int(winner), self.shape)
        h = np.ones(())
        for axis, c in zip(self._axes, centre):
            h = np.multiply.outer(h, np.exp(-((axis - c) ** 2) / (2.0 * sigma * sigma)))
        return h.ravel()

    # --- inputs ------------------------------------------------------------------------------

    def input_vector(self, r: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """U = [r, theta_weight * Theta], shape (n_u,)."""
        r = self._check('r', r, self.dims.n_visual)
        theta = self._check('theta', theta, self.dims.n_joints)
        return np.concatenate([r, self.config.theta_weight * theta])

    @staticmethod
    def _check(name: str, value: np.ndarray, n: int) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (n,):
            raise ValueError(f'{name}: expected shape ({n},), got {arr.shape}')
        if not np.isfinite(arr).all():
            raise ValueError(f'{name}: contains NaN or inf: {arr}')
        return arr

    def winner(self, x: np.ndarray) -> int:
        """Index of the neuron whose weights are nearest the full input x (n_u,)."""
        diff = self.weights - x
        return int(np.argmin(np.einsum('ij,ij->i', diff, diff)))

    def visual_winner(self, r: np.ndarray, theta: np.ndarray | None = None) -> int:
        """Winner on the visual part, plus reach_posture_weight * posture distance if given."""
        nr = self.dims.n_visual
        diff = self.weights[:, :nr] - self._check('r', r, nr)
        d2 = np.einsum('ij,ij->i', diff, diff)
        lam = self.config.reach_posture_weight
        if theta is not None and lam > 0.0:
            th = self.config.theta_weight * self._check('theta', theta, self.dims.n_joints)
            dth = self.weights[:, nr:] - th
            d2 = d2 + lam * np.einsum('ij,ij->i', dth, dth)
        return int(np.argmin(d2))

    # --- learning ----------------------------------------------------------------------------

    def train_step(self, r: np.ndarray, theta: np.ndarray, u: np.ndarray) -> int:
        """One babbling sample (observation r, encoders theta after command u). Returns s."""
        x = self.input_vector(r, theta)
        u = self._check('u', u, self.dims.n_motors)
        cfg = self.config
        s = self.winner(x)
        h = self.neighbourhood(s, cfg.sigma.at(self.t))
        a = (cfg.eps.at(self.t) * h)[:, None]
        if self.jacobians is not None:
            self._train_jacobians(r=x[:self.dims.n_visual], u=u, h=h)
        self.weights += a * (x - self.weights)
        self.motors += a * (u - self.motors)
        self.t += 1
        return s

    def _train_jacobians(self, r: np.ndarray, u: np.ndarray, h: np.ndarray) -> None:
        """Normalized LMS on the residual of the local linear model around each neuron."""
        assert self.jacobians is not None
        d = r - self.weights[:, :self.dims.n_visual]                         # (N, n_r)
        residual = u - self.motors - np.einsum('jmr,jr->jm', self.jacobians, d)   # (N, m)
        gain = self.config.eps_jacobian.at(self.t) * h / (
            np.einsum('jr,jr->j', d, d) + self.config.jacobian_delta)
        self.jacobians += gain[:, None, None] * residual[:, :, None] * d[:, None, :]

    # --- reaching ----------------------------------------------------------------------------

    def reach(self, r_target: np.ndarray, theta: np.ndarray | None = None) -> np.ndarray:
        """Motor command (m,) in [0, 1] for the visual target r_target (n_r,).

        Basic map: V_s of the visual winner s. With local linear maps:
        V_s + A_s (r_target - w_s^r), saturated at the motor range.
        """
        s = self.visual_winner(r_target, theta)
        u = self.motors[s].copy()
        if self.jacobians is not None:
            u += self.jacobians[s] @ (np.asarray(r_target, dtype=np.float64)
                                      - self.weights[s, :self.dims.n_visual])
        return np.clip(u, 0.0, 1.0)

    def correct(self, u: np.ndarray, r_target: np.ndarray, r_hand: np.ndarray,
                theta: np.ndarray) -> np.ndarray:
        """A visually guided fine movement: u + A_c (r_target - r_hand), saturated.

        c is the winner on the full input of where the arm is now ([r_hand, theta]), so the
        Jacobian is the one learned for the current posture branch.
        """
        if self.jacobians is None:
            raise ValueError('corrections need local linear maps (map.llm: true)')
        c = self.winner(self.input_vector(r_hand, theta))
        step = self.jacobians[c] @ (self._check('r_target', r_target, self.dims.n_visual)
                                    - np.asarray(r_hand, dtype=np.float64))
        return np.clip(self._check('u', u, self.dims.n_motors) + step, 0.0, 1.0)

    # --- persistence -------------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write a versioned .npz (no pickle): temp file in the same directory, then rename."""
        path = Path(path)
        meta = {'format': MAP_FORMAT, 'version': MAP_VERSION,
                'config': dataclasses.asdict(self.config), 'dims': dataclasses.asdict(self.dims),
                't': self.t}
        arrays = {'meta': np.array(json.dumps(meta)), 'weights': self.weights,
                  'motors': self.motors}
        if self.jacobians is not None:
            arrays['jacobians'] = self.jacobians
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f'.{path.name}.', suffix='.tmp', dir=path.parent)
        try:
            with os.fdopen(fd, 'wb') as fh:
                np.savez(fh, **arrays)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return path

    @classmethod
    def load(cls, path: str | Path, arm: str | None = None,
             dims: MapDims | None = None) -> SensoryMotorMap:
        """Read a map written by `save`; `arm` / `dims`, if given, must match the file's."""
        path = Path(path)
        if not path.is_file():
            raise MapFileError(f'{path}: no such map file')
        try:
            with np.load(path, allow_pickle=False) as npz:
                data = {key: npz[key] for key in npz.files}
        except (zipfile.BadZipFile, EOFError, OSError, ValueError, KeyError) as exc:
            raise MapFileError(f'{path}: truncated or not a map file ({exc})') from None
        if 'meta' not in data:
            raise MapFileError(f'{path}: not a map file (no "meta" entry)')
        try:
            meta = json.loads(str(data['meta']))
        except json.JSONDecodeError as exc:
            raise MapFileError(f'{path}: corrupt metadata ({exc})') from None
        if not isinstance(meta, dict) or meta.get('format') != MAP_FORMAT:
            raise MapFileError(f'{path}: not a {MAP_FORMAT} map file')
        if meta.get('version') != MAP_VERSION:
            raise MapFileError(f'{path}: map file version {meta.get("version")!r}, '
                               f'this code reads version {MAP_VERSION}')
        try:
            config = MapConfig(**meta['config'])
            file_dims = MapDims(**meta['dims'])
            config.validate()
        except (TypeError, KeyError, ValueError) as exc:
            raise MapFileError(f'{path}: bad configuration in the file ({exc})') from None
        if arm is not None and file_dims.arm != arm:
            raise MapFileError(f'{path}: the map is for arm {file_dims.arm!r}, not {arm!r}')
        if dims is not None and file_dims != dims:
            raise MapFileError(f'{path}: the map has dimensions {file_dims}, expected {dims}')
        smap = cls(config, file_dims)
        n, nu = config.n_neurons, file_dims.n_visual + file_dims.n_joints
        expected = {'weights': (n, nu), 'motors': (n, file_dims.n_motors)}
        if config.llm:
            expected['jacobians'] = (n, file_dims.n_motors, file_dims.n_visual)
        for key, shape in expected.items():
            arr = data.get(key)
            if arr is None:
                raise MapFileError(f'{path}: missing array {key!r}')
            if arr.shape != shape or not np.issubdtype(arr.dtype, np.floating):
                raise MapFileError(f'{path}: array {key!r} has shape {arr.shape} {arr.dtype}, '
                                   f'expected {shape} float')
            if not np.isfinite(arr).all():
                raise MapFileError(f'{path}: array {key!r} contains NaN or inf')
        smap.weights = data['weights'].astype(np.float64)
        smap.motors = data['motors'].astype(np.float64)
        smap.jacobians = data['jacobians'].astype(np.float64) if config.llm else None
        smap.t = int(meta.get('t', 0))
        return smap
