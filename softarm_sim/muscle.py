"""Pneumatic McKibben muscles (rubbertuators) in agonist/antagonist pairs: pure Python and numpy.

Per DOF j two muscles pull on a pulley of radius R_j. At joint angle theta the contractions
(shortening / resting length, 1) are

    eps_ago = eps0 + R (theta - theta_c) / L0,    eps_ant = eps0 - R (theta - theta_c) / L0

Static force: Tondu & Lopez (2000), the Chou-Hannaford model with an end-effect correction k:

    F(P, eps) = pi r0^2 P [a (1 - k eps)^2 - b],   a = 3 / tan^2(alpha0),  b = 1 / sin^2(alpha0)

for 0 <= ... eps < eps_max = (1 - sqrt(b / a)) / k, and 0 beyond (a muscle cannot push).
It rises linearly with pressure P and falls with contraction; its slope dF/deps is
proportional to P, so the joint stiffness grows with the total pressure of the pair
(co-contraction), as in the paper.

Pressure dynamics per chamber: first order towards the command (time constant tau, the
valve and line volume), with the valve's flow limit as a rate limit |dP/dt| <= rate_max,
and the supply range [0, max_kpa].

Hysteresis: braid-on-bladder friction, a Dahl element per DOF. Its state z in [-1, 1]
follows the joint angle rate-independently, dz = sigma |dtheta| (sign(dtheta) - z), and its
torque opposes the motion with a magnitude proportional to the pair's total pressure:
tau_f = -R c_f pi r0^2 (P_ago + P_ant) z. The same command therefore lands at different
angles depending on the direction it was approached from. Constant Coulomb friction,
damping and gravity act in MuJoCo (MJCF `frictionloss`, `damping`).

Units: pressures kPa gauge at the interface (Pa inside the force law), forces N, torques N m,
lengths m, angles rad, time s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from softarm_core.config import ConfigError, require_positive


@dataclass(frozen=True)
class McKibben:
    """Tondu-Lopez static force law of one muscle geometry (arrays broadcast per DOF)."""

    radius_m: np.ndarray | float           # r0: resting radius of the braid, m
    braid_angle_deg: float = 20.0          # alpha0: resting braid angle, deg
    end_correction: float = 1.25           # k: end effects (Tondu-Lopez), 1

    @property
    def a(self) -> float:
        return 3.0 / np.tan(np.deg2rad(self.braid_angle_deg)) ** 2

    @property
    def b(self) -> float:
        return 1.0 / np.sin(np.deg2rad(self.braid_angle_deg)) ** 2

    @property
    def max_contraction(self) -> float:
        """eps_max: the contraction at which the force vanishes, 1 (~0.31 for the defaults)."""
        return (1.0 - np.sqrt(self.b / self.a)) / self.end_correction

    @property
    def area_m2(self) -> np.ndarray | float:
        return np.pi * np.asarray(self.radius_m) ** 2

    def force(self, pressure_kpa: np.ndarray, contraction: np.ndarray) -> np.ndarray:
        """F >= 0, N, for pressure (kPa) and contraction (1), broadcast together."""
        eps = np.asarray(contraction, dtype=np.float64)
        shape = self.a * (1.0 - self.end_correction * eps) ** 2 - self.b
        shape = np.where(eps < self.max_contraction, np.maximum(shape, 0.0), 0.0)
        return self.area_m2 * np.maximum(pressure_kpa, 0.0) * 1e3 * shape

    def force_slope(self, pressure_kpa: np.ndarray, contraction: np.ndarray) -> np.ndarray:
        """dF/deps, N (<= 0 below eps_max), for the stiffness estimate."""
        eps = np.asarray(contraction, dtype=np.float64)
        slope = -2.0 * self.a * self.end_correction * (1.0 - self.end_correction * eps)
        slope = np.where(eps < self.max_contraction, slope, 0.0)
        return self.area_m2 * np.maximum(pressure_kpa, 0.0) * 1e3 * slope


@dataclass
class PneumaticsConfig:
    """Valves, supply and friction of the pneumatic drive (YAML `model.pneumatics.<field>`)."""

    max_kpa: float = 500.0                 # supply limit per chamber, kPa gauge
    stiffness_kpa: float = 400.0           # default total pressure per pair (co-contraction), kPa
    time_constant_s: float = 0.06          # first-order chamber response, s
    max_rate_kpa_s: float = 3000.0         # valve flow limit, kPa/s
    braid_friction: float = 0.25           # c_f: Dahl friction force / (P pi r0^2), 1
    dahl_sigma: float = 60.0               # 1/rad: how fast friction saturates after a reversal
    braid_angle_deg: float = 20.0          # alpha0 of every muscle, deg
    end_correction: float = 1.25           # Tondu-Lopez k, 1

    def validate(self) -> None:
        positive = ('max_kpa', 'stiffness_kpa', 'time_constant_s', 'max_rate_kpa_s',
                    'dahl_sigma', 'end_correction')
        require_positive(self, positive, 'model.pneumatics.')
        if self.stiffness_kpa > 2 * self.max_kpa:
            raise ConfigError(f'model.pneumatics.stiffness_kpa: {self.stiffness_kpa} exceeds '
                              f'2 * max_kpa = {2 * self.max_kpa}')
        if self.braid_friction < 0:
            raise ConfigError('model.pneumatics.braid_friction: must be >= 0')
        if not 5.0 < self.braid_angle_deg < 54.0:  # 54.7 deg: the braid cannot contract
            raise ConfigError('model.pneumatics.braid_angle_deg: must be in (5, 54)')


@dataclass(frozen=True)
class PairGeometry:
    """Anatomy of the muscle pairs, one entry per DOF, shape (J,) each."""

    muscle_radius_m: np.ndarray     # r0, m
    muscle_length_m: np.ndarray     # L0, m
    pulley_radius_m: np.ndarray     # R, m
    pre_contraction: np.ndarray     # eps0 at the centre angle, 1
    centre_rad: np.ndarray          # theta_c, rad


def step_pressure(pressure_kpa: np.ndarray, command_kpa: np.ndarray, dt: float,
                  cfg: PneumaticsConfig) -> np.ndarray:
    """One step of the chamber dynamics: first order with a rate limit. Shapes (J, 2)."""
    change = (command_kpa - pressure_kpa) * (1.0 - np.exp(-dt / cfg.time_constant_s))
    limit = cfg.max_rate_kpa_s * dt
    return np.clip(pressure_kpa + np.clip(change, -limit, limit), 0.0, cfg.max_kpa)


def dahl_step(z: np.ndarray, dtheta: np.ndarray, sigma: float) -> np.ndarray:
    """Exact rate-independent Dahl update for an angle increment dtheta (rad). Shapes (J,).

    (With dtheta = 0 the state stays: sign 0 and exp(0) = 1.)
    """
    direction = np.sign(dtheta)
    return direction + (z - direction) * np.exp(-sigma * np.abs(dtheta))


class MusclePairs:
    """The state and torques of J antagonistic McKibben pairs.

    `command(p)` sets the chamber set points (J, 2) kPa; `torque(theta, dt)` advances the
    pressures and the friction state by dt and returns the joint torques (J,) N m.
    `torque` runs every physics step, so it evaluates the same laws as `McKibben` and
    `step_pressure` with their constants precomputed (tests check they agree).
    """

    def __init__(self, geometry: PairGeometry, cfg: PneumaticsConfig) -> None:
        self.geometry = geometry
        self.cfg = cfg
        self.muscle = McKibben(geometry.muscle_radius_m, cfg.braid_angle_deg, cfg.end_correction)
        self.n = len(geometry.muscle_radius_m)
        gain = geometry.pulley_radius_m / geometry.muscle_length_m  # deps/dtheta, 1/rad
        self._gain = gain
        self._signed_gain = gain[:, None] * np.array([1.0, -1.0])  # (J, 2): ago +, ant -
        self._eps0 = np.asarray(geometry.pre_contraction, dtype=np.float64)[:, None]
        self._a, self._b = self.muscle.a, self.muscle.b
        self._k, self._eps_max = cfg.end_correction, self.muscle.max_contraction
        self._newton_per_kpa = (np.pi * np.asarray(geometry.muscle_radius_m) ** 2 * 1e3)[:, None]
        self._friction_gain = (geometry.pulley_radius_m * cfg.braid_friction
                               * self._newton_per_kpa[:, 0])          # N m per kPa of total
        self._alpha: dict[float, float] = {}
        # `torque` runs in plain floats, one joint after the other: on (J, 2) arrays every
        # numpy call costs a microsecond or more whatever its size, and the per-step path
        # was most of the SoftArm simulator's time (30 us a step in numpy, 8 in floats).
        # The state is kept as lists; the array attributes below are copies made on demand.
        self._per_joint = [tuple(float(v[j]) for v in (
            gain, self._eps0[:, 0], geometry.centre_rad, self._newton_per_kpa[:, 0],
            geometry.pulley_radius_m, self._friction_gain)) for j in range(self.n)]
        self._p: list[list[float]] = [[0.0, 0.0] for _ in range(self.n)]
        self._c: list[list[float]] = [[0.0, 0.0] for _ in range(self.n)]
        self._z: list[float] = [0.0] * self.n
        self._theta: list[float] = [float(t) for t in geometry.centre_rad]

    @property
    def pressure_kpa(self) -> np.ndarray:
        """(J, 2) chamber pressures (agonist, antagonist), kPa gauge (a copy)."""
        return np.array(self._p)

    @property
    def command_kpa(self) -> np.ndarray:
        """(J, 2) chamber set points, kPa gauge (a copy)."""
        return np.array(self._c)

    @property
    def friction_state(self) -> np.ndarray:
        """(J,) Dahl state z in [-1, 1] (a copy)."""
        return np.array(self._z)

    def reset(self, pressure_kpa: np.ndarray, theta: np.ndarray) -> None:
        """Chambers at `pressure_kpa` (J, 2) (also the command), friction relaxed, at theta."""
        self._p = np.array(pressure_kpa, dtype=np.float64).reshape(self.n, 2).tolist()
        self._c = [list(p) for p in self._p]
        self._z = [0.0] * self.n
        self._theta = np.array(theta, dtype=np.float64).reshape(self.n).tolist()

    def command(self, pressure_kpa: np.ndarray) -> None:
        self._c = np.array(pressure_kpa, dtype=np.float64).reshape(self.n, 2).tolist()

    def contractions(self, theta: np.ndarray) -> np.ndarray:
        """(J, 2) contraction of (agonist, antagonist) at angles theta (J,)."""
        return self._eps0 + self._signed_gain * (theta - self.geometry.centre_rad)[:, None]

    def forces(self, pressure_kpa: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """(J, 2) N: the Tondu-Lopez force of every muscle (as `McKibben.force`)."""
        eps = self.contractions(theta)
        shape = self._a * (1.0 - self._k * eps) ** 2 - self._b
        shape = np.where(eps < self._eps_max, np.maximum(shape, 0.0), 0.0)
        return self._newton_per_kpa * np.maximum(pressure_kpa, 0.0) * shape

    def static_torque(self, pressure_kpa: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """(J,) N m of the pairs without friction: R (F_ago - F_ant)."""
        f = self.forces(pressure_kpa, theta)
        return self.geometry.pulley_radius_m * (f[:, 0] - f[:, 1])

    def stiffness(self, pressure_kpa: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """(J,) N m / rad: -d(static torque)/dtheta, grows with the total pressure."""
        r0 = np.asarray(self.geometry.muscle_radius_m)[:, None]
        pair = McKibben(r0, self.cfg.braid_angle_deg, self.cfg.end_correction)
        s = pair.force_slope(pressure_kpa, self.contractions(theta))
        return -self.geometry.pulley_radius_m * self._gain * (s[:, 0] + s[:, 1])

    def friction_torque(self, pressure_kpa: np.ndarray) -> np.ndarray:
        """(J,) N m of the braid friction (Dahl) at the current friction state."""
        return -self._friction_gain * pressure_kpa.sum(axis=1) * self.friction_state

    def torque(self, theta: np.ndarray, dt: float) -> list[float]:
        """Advance the chambers and the friction state by dt to angles theta (J,); the (J,)
        joint torques, N m, as a list (what `MjData.ctrl` takes). The same laws as
        `step_pressure`, `dahl_step`, `static_torque` and `friction_torque`, in floats."""
        alpha = self._alpha.get(dt)
        if alpha is None:
            alpha = self._alpha.setdefault(dt, 1.0 - math.exp(-dt / self.cfg.time_constant_s))
        limit, top = self.cfg.max_rate_kpa_s * dt, self.cfg.max_kpa
        a, b, k, eps_max, sigma = self._a, self._b, self._k, self._eps_max, self.cfg.dahl_sigma
        angles = theta.tolist()
        out = []
        for j, (gain, eps0, centre, n_per_kpa, pulley, friction) in enumerate(self._per_joint):
            p, c = self._p[j], self._c[j]
            for i in (0, 1):     # step_pressure: first order, rate limit, supply range
                change = min(max((c[i] - p[i]) * alpha, -limit), limit)
                p[i] = min(max(p[i] + change, 0.0), top)
            moved = angles[j] - self._theta[j]
            if moved != 0.0:     # dahl_step (no motion: the state stays)
                direction = 1.0 if moved > 0.0 else -1.0
                self._z[j] = direction + (self._z[j] - direction) * math.exp(-sigma * abs(moved))
            x = gain * (angles[j] - centre)
            force = []
            for eps, pressure in ((eps0 + x, p[0]), (eps0 - x, p[1])):
                shape = a * (1.0 - k * eps) ** 2 - b if eps < eps_max else 0.0
                force.append(n_per_kpa * pressure * shape if shape > 0.0 else 0.0)
            out.append(pulley * (force[0] - force[1]) - friction * (p[0] + p[1]) * self._z[j])
        self._theta = angles
        return out

    def pressures_settled(self, tol_kpa: float = 1.0) -> bool:
        return all(abs(p - c) < tol_kpa for pj, cj in zip(self._p, self._c, strict=True)
                   for p, c in zip(pj, cj, strict=True))
