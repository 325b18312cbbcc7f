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
On the planar arm the posture input makes each V_j land the hand closer to its w_j^r and
lowers the reach error; on the SoftArm it does not pay: its 5 encoders include DOFs that
barely move the hand (wrist roll), so neurons spent on them coarsen the visual resolution,
and config/softarm.yaml sets 0. The figures and the command that measures them:
docs/design.md, "Design measurements".

Reach output saturates at the motor range [0, 1] (the local linear term can point outside).
A training step only touches the lattice window where h_js > 1e-20 (see H_CUTOFF_SIGMAS).

Array shapes: N neurons, n_r visual dims, n_theta joint angles, m motors, n_u = n_r + n_theta.
"""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from softarm_core import atomic_write
from softarm_core.config import ConfigError, require_positive

MAP_FORMAT = 'softarm_control.learning.sofm'
#: 2 added `resume` (the trainer's own state, for continuing an interrupted babbling session);
#: version 1 files (no such entry) are still read.
MAP_VERSION = 2
READ_VERSIONS = (1, 2)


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
        return float(value) if value.ndim == 0 else value


@dataclass
class MapConfig:
    """Hyper-parameters of the map (the `map.*` keys of the `sofm_controller` section)."""

    lattice: list[int] = field(default_factory=lambda: [20, 20])
    steps: int = 3000               # length of the eps / sigma schedules (babbling steps)
    eps_start: float = 0.5
    eps_end: float = 0.02
    sigma_start: float = 5.0        # lattice units
    sigma_end: float = 0.3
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
        require_positive(self, ('sigma_start', 'sigma_end', 'jacobian_delta'), 'map.')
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
        self._nu = nr + dims.n_joints
        # One array holds [w_j, V_j] per row, so a Kohonen step and eq. 4 (same eps * h) are
        # a single update of the row. Textbook start: random weights in the unit box of U
        # (r is normalized to [0, 1], scaled Theta centred on 0) and random V (paper).
        self._proto = np.concatenate(
            [rng.uniform(0.0, 1.0, (n, nr)),
             rng.uniform(-0.5, 0.5, (n, dims.n_joints)) * config.theta_weight,
             rng.uniform(0.0, 1.0, (n, m))], axis=1)
        self.jacobians = np.zeros((n, m, nr)) if config.llm else None
        self.t = 0
        # What the process training the map needs to continue where it stopped (JSON-able:
        # e.g. the babbling RNG state and counts, learning.babbling.BabbleSession). Saved and
        # loaded with the map, never interpreted here; None when there is none.
        self.resume: dict | None = None
        self._refresh()
        # The schedules, tabulated per step (plain floats: the per-step path stays cheap).
        steps = np.arange(config.steps)
        self._eps_table = config.eps.at(steps).tolist()
        self._sigma_table = config.sigma.at(steps).tolist()
        self._eps_jacobian_table = config.eps_jacobian.at(steps).tolist()
        # Per lattice axis, squared distances between indices (n_k, n_k); the Gaussian is
        # separable, so h is an outer product of per-axis Gaussians.
        self._axes = [np.arange(k, dtype=np.float64) for k in self.shape]
        self._axis_d2 = [(a[:, None] - a[None, :]) ** 2 for a in self._axes]
        self._coords = [tuple(int(i) for i in c) for c in
                        zip(*np.unravel_index(np.arange(n), self.shape))]
        self._grid = self._proto.reshape(self.shape + (self._proto.shape[1],))
        self._w = self._proto[:, :self._nu]          # views; _proto is only written in place

    # Neurons farther than H_CUTOFF_SIGMAS * sigma along a lattice axis have h < 1e-20: their
    # update is below the rounding of a double, so a step touches only the lattice window
    # inside that radius (equal to the full update up to that rounding; tested).
    H_CUTOFF_SIGMAS = math.sqrt(2.0 * math.log(1e20))

    def _refresh(self) -> None:
        w = self._proto[:, :self._nu]
        self._half_sqnorm = 0.5 * np.einsum('ij,ij->i', w, w)   # |w_j|^2 / 2 (N,), winner search

    @property
    def weights(self) -> np.ndarray:
        """(N, n_u) input weights (a view). Assign a new array rather than editing in place:
        the winner search caches |w_j|^2."""
        return self._proto[:, :self._nu]

    @weights.setter
    def weights(self, value: np.ndarray) -> None:
        self._set('weights', slice(0, self._nu), value)
        self._refresh()

    @property
    def motors(self) -> np.ndarray:
        """(N, m) motor vectors V_j (a view)."""
        return self._proto[:, self._nu:]

    @motors.setter
    def motors(self, value: np.ndarray) -> None:
        self._set('motors', slice(self._nu, None), value)

    def _set(self, name: str, cols: slice, value: np.ndarray) -> None:
        value = np.asarray(value, dtype=np.float64)
        if value.shape != self._proto[:, cols].shape:
            raise ValueError(f'{name}: expected shape {self._proto[:, cols].shape}, '
                             f'got {value.shape}')
        self._proto[:, cols] = value

    # --- geometry ----------------------------------------------------------------------------

    @property
    def n_neurons(self) -> int:
        return self.weights.shape[0]

    def lattice_positions(self) -> np.ndarray:
        """(N, d) integer lattice coordinates of each neuron (C order, as the flat index)."""
        return np.stack(np.unravel_index(np.arange(self.n_neurons), self.shape), axis=1)

    def neighbourhood(self, winner: int, sigma: float) -> np.ndarray:
        """h_js, shape (N,): Gaussian of the lattice distance to neuron `winner`."""
        pos = self.lattice_positions()
        d2 = ((pos - pos[int(winner)]) ** 2).sum(axis=1)
        return np.exp(-d2 / (2.0 * sigma * sigma))

    # --- inputs ------------------------------------------------------------------------------

    def input_vector(self, r: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """U = [r, theta_weight * Theta], shape (n_u,)."""
        nr, nj = self.dims.n_visual, self.dims.n_joints
        r, theta = np.asarray(r, dtype=np.float64), np.asarray(theta, dtype=np.float64)
        if r.shape != (nr,) or theta.shape != (nj,):
            self._check('r', r, nr), self._check('theta', theta, nj)
        x = np.empty(nr + nj)
        x[:nr] = r
        np.multiply(theta, self.config.theta_weight, out=x[nr:])
        if not math.isfinite(x.dot(x)):     # one cheap test; name the culprit if it fails
            self._check('r', r, nr), self._check('theta', theta, nj)
        return x

    @staticmethod
    def _check(name: str, value: np.ndarray, n: int) -> np.ndarray:
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (n,):
            raise ValueError(f'{name}: expected shape ({n},), got {arr.shape}')
        if not np.isfinite(arr).all():
            raise ValueError(f'{name}: contains NaN or inf: {arr}')
        return arr

    def winner(self, x: np.ndarray) -> int:
        """Index of the neuron whose weights are nearest the full input x (n_u,).

        |w - x|^2 / 2 = |w|^2 / 2 - w.x + |x|^2 / 2, |w|^2 cached: one matrix-vector product."""
        return int(np.argmin(self._half_sqnorm - self.weights @ np.asarray(x)))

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
        nr, nu = self.dims.n_visual, self._nu
        if np.shape(r) != (nr,) or np.shape(theta) != (self.dims.n_joints,) \
                or np.shape(u) != (self.dims.n_motors,):
            self._check_all(r, theta, u)
        z = np.empty(self._proto.shape[1])      # [x, u]: the row target of w_j and V_j
        z[:nr] = r
        np.multiply(theta, self.config.theta_weight, out=z[nr:nu])
        z[nu:] = u
        if not math.isfinite(z.dot(z)):         # one cheap test; name the culprit if it fails
            self._check_all(r, theta, u)
        t = min(self.t, len(self._eps_table) - 1)
        s = int((self._half_sqnorm - self._w @ z[:nu]).argmin())
        window, h = self._window(s, self._sigma_table[t])
        rows = self._grid[window]                                # a view of the window
        if self.jacobians is not None:
            jac = self.jacobians.reshape(self.shape + self.jacobians.shape[1:])[window]
            self._train_jacobians(jac, rows[..., :nu], rows[..., nu:], z[:nr], z[nu:], h)
        h *= self._eps_table[t]
        rows += h[..., None] * (z - rows)
        w = rows[..., :nu]
        half = self._half_sqnorm.reshape(self.shape)[window]
        np.einsum('...i,...i->...', w, w, out=half)
        half *= 0.5
        self.t += 1
        return s

    def _check_all(self, r: np.ndarray, theta: np.ndarray, u: np.ndarray) -> None:
        self._check('r', r, self.dims.n_visual)
        self._check('theta', theta, self.dims.n_joints)
        self._check('u', u, self.dims.n_motors)

    def _window(self, winner: int, sigma: float) -> tuple[tuple[slice, ...], np.ndarray]:
        """The lattice window around `winner` where h matters, and h on it (window shape)."""
        radius = int(self.H_CUTOFF_SIGMAS * sigma) + 1
        slices, d2 = [], None
        for axis_d2, c in zip(self._axis_d2, self._coords[winner]):
            lo, hi = max(0, c - radius), min(len(axis_d2), c + radius + 1)
            slices.append(slice(lo, hi))
            row = axis_d2[c, lo:hi]
            d2 = row if d2 is None else d2[..., None] + row     # squared lattice distance
        return tuple(slices), np.exp(d2 * (-0.5 / (sigma * sigma)))

    def _train_jacobians(self, jac: np.ndarray, w: np.ndarray, v: np.ndarray, r: np.ndarray,
                         u: np.ndarray, h: np.ndarray) -> None:
        """Normalized LMS on the residual of each neuron's local linear model (window views:
        jac (..., m, n_r), w (..., n_u), v (..., m), h (...))."""
        d = r - w[..., :self.dims.n_visual]                                   # (..., n_r)
        residual = u - v - np.einsum('...mr,...r->...m', jac, d)               # (..., m)
        gain = self._eps_jacobian_table[min(self.t, len(self._eps_table) - 1)] * h / (
            np.einsum('...r,...r->...', d, d) + self.config.jacobian_delta)
        jac += (gain[..., None] * residual)[..., :, None] * d[..., None, :]

    # --- reaching ----------------------------------------------------------------------------

    def reach(self, r_target: np.ndarray, theta: np.ndarray | None = None,
              linear: bool = True) -> np.ndarray:
        """Motor command (m,) in [0, 1] for the visual target r_target (n_r,).

        Basic map (or `linear` False): V_s of the visual winner s (paper eq. 3). With local
        linear maps: V_s + A_s (r_target - w_s^r), saturated at the motor range.
        """
        s = self.visual_winner(r_target, theta)
        u = self.motors[s].copy()
        if linear and self.jacobians is not None:
            u += self.jacobians[s] @ (np.asarray(r_target, dtype=np.float64)
                                      - self.weights[s, :self.dims.n_visual])
        return np.clip(u, 0.0, 1.0)

    def correct(self, u: np.ndarray, r_target: np.ndarray, r_hand: np.ndarray,
                theta: np.ndarray, jacobian: np.ndarray | None = None) -> np.ndarray:
        """A visually guided fine movement: u + A_c (r_target - r_hand), saturated.

        c is the winner on the full input of where the arm is now ([r_hand, theta]), so the
        Jacobian is the one learned for the current posture branch. `jacobian` (m, n_r), if
        given, is used instead of A_c (a reach's own refined estimate).
        """
        if jacobian is None:
            jacobian = self.correction_jacobian(r_hand, theta)
        step = jacobian @ (
            self._check('r_target', r_target, self.dims.n_visual)
            - np.asarray(r_hand, dtype=np.float64))
        return np.clip(self._check('u', u, self.dims.n_motors) + step, 0.0, 1.0)

    def correction_jacobian(self, r_hand: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """A_c (m, n_r) of a correction from where the arm is now: c is the winner on the
        full input [r_hand, theta] (a copy: a caller may refine it)."""
        if self.jacobians is None:
            raise ValueError('corrections need local linear maps (map.llm: true)')
        return self.jacobians[self.winner(self.input_vector(r_hand, theta))].copy()

    # --- persistence -------------------------------------------------------------------------

    def save(self, path: str | Path) -> Path:
        """Write a versioned .npz (no pickle): temp file in the same directory, then rename."""
        path = Path(path)
        meta = {'format': MAP_FORMAT, 'version': MAP_VERSION,
                'config': dataclasses.asdict(self.config), 'dims': dataclasses.asdict(self.dims),
                't': self.t, 'resume': self.resume}
        arrays = {'meta': np.array(json.dumps(meta)), 'weights': self.weights,
                  'motors': self.motors}
        if self.jacobians is not None:
            arrays['jacobians'] = self.jacobians
        return atomic_write.savez(path, arrays)

    @classmethod
    def load(cls, path: str | Path, arm: str | None = None,
             dims: MapDims | None = None) -> SensoryMotorMap:
        """Read a map written by `save`; `arm` / `dims`, if given, must match the file's."""
        path = Path(path)
        if not path.is_file():
            raise MapFileError(f'{path}: no such map file')
        if not zipfile.is_zipfile(path):
            raise MapFileError(f'{path}: truncated or not a map file (not an .npz archive)')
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
        if meta.get('version') not in READ_VERSIONS:
            raise MapFileError(f'{path}: map file version {meta.get("version")!r}, '
                               f'this code reads versions {list(READ_VERSIONS)}')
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
        smap.weights = data['weights']
        smap.motors = data['motors']
        smap.jacobians = data['jacobians'].astype(np.float64) if config.llm else None
        smap.t = int(meta.get('t', 0))
        resume = meta.get('resume')
        if resume is not None and not isinstance(resume, dict):
            raise MapFileError(f'{path}: bad resume state in the file ({type(resume).__name__})')
        smap.resume = resume
        return smap
