"""The cerebellar set C (paper eq. 5-12): correction of the map's command by practice.

Pure numpy. The sensory map gives V_s for a target; this module adds the cerebellar command
v_c (eq. 10) and learns, per task, the projections e that made a movement accurate enough.

Pieces (paper -> code)
- eq. 5  `signed_wrist_angle`: gamma, the angle at the wrist between target and hand, signed
  by the wrist's rotation direction.
- eq. 6  `normalized_angle`: gamma-hat = (gamma + pi) / 2 pi in [0, 1].
- eq. 7  `CerebellarSet.nearest`: the neuron c whose phi_c is nearest gamma-hat.
- eq. 8  `Cerebellum.correction`: v_c = kappa * e_c * f(phi_c), per joint kappa (f depends on
  the variant, below).
- eq. 9  `TaskMemory`: e_c (and the correction it produced) stored per task on success; a new
  uniform deviate in [0, 1]^m otherwise.
- eq. 10 `Practice.next_goal`: V_s + v_c, clipped to [0, 1] with a counted warning.
- eq. 11-12 `Practice.check`: delta = |r_p - r_q| at each point q of a movement, psi = 1 when
  delta <= delta-hat; the movement stops there and the task's correction is stored
  (`Practice.finish`).

Units. Targets and hands are points r in the controller's observation space (the normalized
pixel coordinates the map is trained on); distances are taken after `scale` (pixels per
normalized unit, so u and v count alike). delta-hat and the task tolerance are fractions of
the workspace extent *in that space* (the largest side of the box of hands observed while
babbling), the observed counterpart of the scoring's world extent. For several cameras,
delta is the root mean square over the cameras of the per-camera pixel distance (one camera
or two give comparable numbers). Task tolerance: targets whose delta to a stored task's
target is <= `task_tolerance` (default 0.5 % of the workspace, half of delta-hat: a target
that close is reached by the same correction to within delta-hat) are the same task.

Variants (the paper is ambiguous; docs/design.md, "Algorithms"). All share eq. 5-7, 9, 11, 12; they differ in
eq. 8's factor and in where a practice movement starts:
- `literal`: eq. 8 as printed, v_c = kappa * e * phi_c with e, phi in [0, 1]: every joint is
  only ever pushed one way. Each practice iteration restarts from V_s (the arm goes back to the
  map's posture, then moves V_s -> V_s + v_c checking every point).
- `signed`: v_c = kappa * e * (2 phi_c - 1): the sign of gamma (through phi_c) sets the
  direction, restarting from V_s each iteration.
- `signed_accumulating`: the same signed v_c, but applied from the current command: each
  iteration moves from where the previous one ended (u_k = u_{k-1} + v_c(gamma_k)), gamma is
  measured again at the new posture, so practice is a closed loop on the wrist angle.
- `signed_best`: as `signed_accumulating`, but an iteration that ends further from the target
  than the best posture so far is undone: the next one starts from the best command (a
  hill climber; the practice keeps what worked).
- `bipolar_best`: beyond the printed text: the projections act bipolar, v_c = kappa *
  (2 e - 1) * phi_c with e ~ U[0, 1] as in eq. 9 (a projection above 1/2 excites the joint's
  motor cell, below inhibits it), practised from the best posture like `signed_best`. With
  e in [0, 1] times one common factor every joint moves the same way, so from a posture the
  hand can only move inside two opposite cones of directions (roughly rotations about the
  shoulder); a radial error (reach further or less far) needs joints moving in opposite
  directions, which only the bipolar reading provides in one movement.
- `jacobian_best`: beyond the paper, which has no direction information (eq. 5-7 only scale
  the step): the practice estimates the local Jacobian J = dp/du of the hand's point p in
  the measuring space from its own movements (Broyden's rank-one update on every movement's
  observed start and end, carried from task to task as the estimate to begin with) and
  steps along J's damped least-squares inverse towards the target, capped at kappa per
  joint, plus `explore` times the bipolar deviate of eq. 8 (scaled by the observed error as
  adaptive kappa scales it): exploration that keeps the estimate from going blind in the
  directions it has not seen. Until there is an estimate (the first movement ever) it is
  `bipolar_best`. Practised from the best posture like `bipolar_best`.
What is stored on success (eq. 9) is the cerebellar output that led to the accurate point:
the correction `v = u_q - V_s` at the stopping point q (and, for the record, the neuron c and
the e that produced it, scaled by how far along the movement q was). Replaying a stored task
commands V_s + v (the arm rests where psi was confirmed), so it is reached on the first try
whatever the variant, up to the observation noise at the delta-hat boundary (the stored
point lies just inside it); a replay that misses resumes practice from the stored command.

Beyond the paper: `adaptive_kappa`. The paper's discussion names the open problem of one
fixed kappa serving the whole workspace. With `adaptive_kappa` the step scales with the
observed error: kappa_eff^i = kappa^i * clip(delta / kappa_error_ref, scale_min, scale_max),
delta being the current hand-target distance (fraction of workspace). Far from the target the
correction is large, near it small, so the same kappa serves targets the map reaches well
and badly (for the restarting variants, delta at V_s fixes the scale per task).
"""

from __future__ import annotations

import enum
import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from softarm_core.config import ConfigError

log = logging.getLogger(__name__)


class Variant(str, enum.Enum):
    """Readings of eq. 8 and of where practice starts (module docstring)."""

    LITERAL = 'literal'
    SIGNED = 'signed'
    SIGNED_ACCUMULATING = 'signed_accumulating'
    SIGNED_BEST = 'signed_best'
    BIPOLAR_BEST = 'bipolar_best'
    JACOBIAN_BEST = 'jacobian_best'

    @property
    def signed(self) -> bool:
        """eq. 8's factor is 2 phi_c - 1 (sign of gamma) instead of phi_c."""
        return self in (Variant.SIGNED, Variant.SIGNED_ACCUMULATING, Variant.SIGNED_BEST)

    @property
    def bipolar(self) -> bool:
        """The projections act as 2 e - 1 in [-1, 1] (excite or inhibit a joint)."""
        return self in (Variant.BIPOLAR_BEST, Variant.JACOBIAN_BEST)

    @property
    def accumulating(self) -> bool:
        """Practice moves on from where the last movement ended (or the best one)."""
        return self in (Variant.SIGNED_ACCUMULATING, Variant.SIGNED_BEST, Variant.BIPOLAR_BEST,
                        Variant.JACOBIAN_BEST)

    @property
    def keeps_best(self) -> bool:
        """A movement that ended further from the target is undone (hill climbing)."""
        return self in (Variant.SIGNED_BEST, Variant.BIPOLAR_BEST, Variant.JACOBIAN_BEST)

    @property
    def directed(self) -> bool:
        """The direction of a correction comes from an estimated Jacobian (beyond the paper)."""
        return self is Variant.JACOBIAN_BEST

    @classmethod
    def parse(cls, name: str) -> Variant:
        try:
            return cls(name)
        except ValueError:
            raise ConfigError(f'variant {name!r} is not one of {[v.value for v in cls]}') from None


VARIANT_NAMES: tuple[str, ...] = tuple(v.value for v in Variant)


# --- eq. 5-7 -----------------------------------------------------------------------------------

def signed_wrist_angle(target: np.ndarray, wrist: np.ndarray, hand: np.ndarray,
                       axis: np.ndarray | float | None = None, eps: float = 1e-9) -> float:
    """gamma (eq. 5), rad in (-pi, pi]: the angle at the wrist from the hand to the target.

    target, wrist, hand: shape (2,) (a plane: the planar arm, or one camera image) or (3,).
    The magnitude is eq. 5's arccos of the normalized dot product of r_p = target - wrist and
    r_theta = hand - wrist (computed as atan2(|r_theta x r_p|, r_theta . r_p), the same angle
    without arccos's loss of precision near 0 and pi).
    The sign: positive when rotating the wrist in its positive direction turns the hand
    towards the target, i.e. the sign of (r_theta x r_p) . axis.
    - 2-D: `axis` is a scalar +1 (default: the wrist's positive rotation is counter-clockwise
      in these coordinates) or -1 (clockwise, e.g. an image with v pointing down); the sign
      is that of the 2-D cross product times `axis`.
    - 3-D: `axis` (3,) is the wrist joint's axis in the same frame (any length > 0).
    Ties: a target on the hand's ray (0) or exactly opposite (+pi), or in 3-D in the plane
    of the axis and r_theta (zero axial component), counts as positive.
    Degenerate: if the hand or the target sits on the wrist (|r| <= eps) the angle is
    undefined; gamma = 0 (no preferred rotation, gamma-hat = 0.5).
    """
    p = np.asarray(target, dtype=np.float64) - np.asarray(wrist, dtype=np.float64)
    h = np.asarray(hand, dtype=np.float64) - np.asarray(wrist, dtype=np.float64)
    if p.shape != h.shape or p.shape not in ((2,), (3,)):
        raise ValueError(f'target, wrist, hand must all have shape (2,) or (3,), '
                         f'got {np.shape(target)}, {np.shape(wrist)}, {np.shape(hand)}')
    if not (np.isfinite(p).all() and np.isfinite(h).all()):
        raise ValueError('target, wrist, hand must be finite')
    if np.linalg.norm(p) <= eps or np.linalg.norm(h) <= eps:
        return 0.0
    if p.shape == (2,):
        direction = 1.0 if axis is None else float(np.asarray(axis, dtype=np.float64))
        if direction not in (1.0, -1.0):
            raise ValueError(f'in the plane, axis must be +1 or -1, got {axis!r}')
        cross = float(h[0] * p[1] - h[1] * p[0])
        magnitude = float(np.arctan2(abs(cross), float(h @ p)))
        axial = direction * cross
    else:
        if axis is None:
            raise ValueError('3-D points need the wrist joint axis to sign gamma')
        a = np.asarray(axis, dtype=np.float64)
        if a.shape != (3,) or not np.isfinite(a).all() or np.linalg.norm(a) <= eps:
            raise ValueError(f'axis must be a finite nonzero (3,) vector, got {axis!r}')
        c = np.cross(h, p)
        magnitude = float(np.arctan2(np.linalg.norm(c), float(h @ p)))
        axial = float(c @ a)
    return magnitude if axial >= 0.0 else -magnitude


def normalized_angle(gamma: float) -> float:
    """gamma-hat (eq. 6) = (gamma + pi) / (2 pi), in [0, 1] for gamma in [-pi, pi]."""
    if not -np.pi - 1e-9 <= gamma <= np.pi + 1e-9:
        raise ValueError(f'gamma = {gamma} is outside [-pi, pi]')
    return float(np.clip((gamma + np.pi) / (2.0 * np.pi), 0.0, 1.0))


class CerebellarSet:
    """The D neurons of C, each with a random phi_j in [0, 1] (fixed after creation)."""

    def __init__(self, phi: np.ndarray) -> None:
        phi = np.asarray(phi, dtype=np.float64)
        if phi.ndim != 1 or phi.size == 0 or (phi < 0).any() or (phi > 1).any():
            raise ValueError(f'phi must be a non-empty (D,) array in [0, 1], got shape {phi.shape}')
        self.phi = phi

    @classmethod
    def random(cls, n_neurons: int, rng: np.random.Generator) -> CerebellarSet:
        if n_neurons < 1:
            raise ValueError(f'the cerebellar set needs at least one neuron, got {n_neurons}')
        return cls(rng.uniform(0.0, 1.0, n_neurons))

    def nearest(self, gamma_hat: float) -> int:
        """c of eq. 7: argmin_j |phi_j - gamma-hat| (the lowest index on a tie)."""
        return int(np.argmin(np.abs(self.phi - gamma_hat)))


# --- eq. 9: the task memory ---------------------------------------------------------------------

@dataclass
class TaskEntry:
    """What practice stored for one task."""

    target: np.ndarray      # (d,) observation-space target that defines the task
    neuron: int             # c at the start of the successful practice
    e: np.ndarray           # (m,) the projections e_c^i (scaled to the stopping point)
    correction: np.ndarray  # (m,) v = u_q - V_s, the cerebellar output at the stopping point


class TaskMemory:
    """e (eq. 9) keyed by task: targets within `tolerance` (absolute, observation units) of a
    stored target are the same task; the nearest stored one answers."""

    def __init__(self, n_motors: int, dim: int | None = None, tolerance: float = 0.0) -> None:
        if tolerance < 0:
            raise ValueError(f'task tolerance must be >= 0, got {tolerance}')
        self.n_motors = n_motors
        self.tolerance = float(tolerance)
        self.targets = np.zeros((0, dim or 0))
        self.neurons = np.zeros(0, dtype=np.int64)
        self.e = np.zeros((0, n_motors))
        self.corrections = np.zeros((0, n_motors))

    def __len__(self) -> int:
        return len(self.neurons)

    def _index(self, target: np.ndarray) -> int | None:
        if len(self) == 0:
            return None
        d = np.linalg.norm(self.targets - target, axis=1)
        i = int(np.argmin(d))
        return i if d[i] <= self.tolerance else None

    def lookup(self, target: np.ndarray) -> TaskEntry | None:
        """The stored entry of the task `target` (d,) belongs to, or None (a miss)."""
        target = self._check_target(target)
        i = self._index(target)
        if i is None:
            return None
        return TaskEntry(self.targets[i].copy(), int(self.neurons[i]), self.e[i].copy(),
                         self.corrections[i].copy())

    def store(self, entry: TaskEntry) -> None:
        """Store (or replace, if the task is known) one task's projections."""
        target = self._check_target(entry.target)
        for name, arr in (('e', entry.e), ('correction', entry.correction)):
            if np.shape(arr) != (self.n_motors,):
                raise ValueError(f'{name} must have shape ({self.n_motors},), got {np.shape(arr)}')
        i = self._index(target)
        if i is None:
            self.targets = np.vstack([self.targets, target[None]])
            self.neurons = np.append(self.neurons, entry.neuron)
            self.e = np.vstack([self.e, entry.e[None]])
            self.corrections = np.vstack([self.corrections, entry.correction[None]])
        else:
            self.targets[i], self.neurons[i] = target, entry.neuron
            self.e[i], self.corrections[i] = entry.e, entry.correction

    def _check_target(self, target: np.ndarray) -> np.ndarray:
        t = np.asarray(target, dtype=np.float64)
        if self.targets.shape[1] == 0 and len(self) == 0:
            self.targets = np.zeros((0, t.size))
        if t.shape != (self.targets.shape[1],) or not np.isfinite(t).all():
            raise ValueError(f'task target must be a finite ({self.targets.shape[1]},) array, '
                             f'got shape {t.shape}')
        return t

    # persistence: plain arrays (no pickle), see softarm_control.learning.task_memory
    def to_arrays(self) -> dict[str, np.ndarray]:
        return {'targets': self.targets, 'neurons': self.neurons, 'e': self.e,
                'corrections': self.corrections, 'tolerance': np.array(self.tolerance)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], n_motors: int) -> TaskMemory:
        mem = cls(n_motors, tolerance=float(arrays['tolerance']))
        targets = np.asarray(arrays['targets'], dtype=np.float64)
        k = len(targets)
        neurons = np.asarray(arrays['neurons'], dtype=np.int64)
        e = np.asarray(arrays['e'], dtype=np.float64)
        corrections = np.asarray(arrays['corrections'], dtype=np.float64)
        if targets.ndim != 2 or neurons.shape != (k,) or e.shape != (k, n_motors) \
                or corrections.shape != (k, n_motors):
            raise ValueError(f'task memory arrays have inconsistent shapes: targets '
                             f'{targets.shape}, '
                             f'neurons {neurons.shape}, e {e.shape}, corrections '
                             f'{corrections.shape} (expected {n_motors} motors)')
        mem.targets, mem.neurons, mem.e, mem.corrections = targets, neurons, e, corrections
        return mem


# --- configuration and the corrector -----------------------------------------------------------

@dataclass
class CerebellumConfig:
    """The cerebellar stage (config/<arm>.yaml, section `cerebellar_corrector`)."""

    variant: str = 'bipolar_best'      # the reading that measured best (planar, limb3d)
    neurons: int = 100                 # D
    kappa: list[float] = field(default_factory=lambda: [0.1])  # one value, or one per joint
    delta_hat: float = 0.01            # eq. 12, fraction of the workspace extent
    stop_margin: float = 0.2           # psi = 1 when delta <= (1 - stop_margin) * delta_hat:
    #                                    stopping at the first observation below delta-hat
    #                                    left the true error on the threshold (0.2: planar,
    #                                    seeds 5 and 7, every target within by ground truth)
    task_tolerance: float = 0.005      # same task if targets are this close (fraction of extent)
    adaptive_kappa: bool = False
    kappa_error_ref: float = 0.05      # adaptive: delta (fraction) at which kappa is unscaled
    kappa_scale_min: float = 0.05
    kappa_scale_max: float = 2.0
    explore: float = 0.3               # jacobian_best: share of eq. 8's deviate added to the step
    jacobian_damping: float = 0.01     # jacobian_best: lambda of the damped inverse, relative
    #                                    to the mean squared singular value of J
    learn_min_delta: float = 0.5       # jacobian_best: learn from movements of the hand longer
    #                                    than this fraction of delta-hat (shorter: noise)
    # ablations (what each part of the paper's rule contributes; `--ablation`):
    fixed_phi: bool = False            # phi_c = 1 whatever gamma: eq. 5-7 play no part
    memory: bool = True                # False: no task is stored or replayed (eq. 9 off)
    seed: int = 0

    def validate(self) -> None:
        Variant.parse(self.variant)
        if self.neurons < 1:
            raise ConfigError(f'neurons: {self.neurons} must be >= 1')
        if not self.kappa or any(not np.isfinite(k) or k <= 0 for k in self.kappa):
            raise ConfigError(f'kappa: {self.kappa} must be one or more positive numbers')
        if not 0 < self.delta_hat < 1:
            raise ConfigError(f'delta_hat: {self.delta_hat} must be a fraction in (0, 1)')
        if not 0 <= self.stop_margin < 1:
            raise ConfigError(f'stop_margin: {self.stop_margin} must be a fraction in [0, 1)')
        if not 0 <= self.task_tolerance < 1:
            raise ConfigError(f'task_tolerance: {self.task_tolerance} must be in [0, 1)')
        if self.kappa_error_ref <= 0:
            raise ConfigError(f'kappa_error_ref: {self.kappa_error_ref} must be > 0')
        if not 0 < self.kappa_scale_min <= self.kappa_scale_max:
            raise ConfigError(f'kappa_scale_min/max: need 0 < {self.kappa_scale_min} <= '
                              f'{self.kappa_scale_max}')
        if not (np.isfinite(self.explore) and self.explore >= 0):
            raise ConfigError(f'explore: {self.explore} must be >= 0')
        if not (np.isfinite(self.jacobian_damping) and self.jacobian_damping > 0):
            raise ConfigError(f'jacobian_damping: {self.jacobian_damping} must be > 0')


class Cerebellum:
    """The set C, its task memory and the correction rule of one variant.

    n_motors: m. extent: the workspace extent in the units of the distances
    (delta-hat and the task tolerance are fractions of it). scale: (n_r,) multiplier from r
    to pixels (None = 1). n_views: cameras concatenated in an observation (delta is the RMS
    over them). metric: optional r -> point (e.g. triangulated world position, (3,), or None
    if it cannot be had); when given, distances and task keys are taken between these points
    (stereo: world distances, so "1 % of the workspace" means the scoring's 1 %) and
    `extent` is in its units.
    """

    def __init__(self, cfg: CerebellumConfig, n_motors: int, extent: float,
                 n_views: int = 1, scale: np.ndarray | None = None,
                 metric: Callable[[np.ndarray], np.ndarray | None] | None = None) -> None:
        cfg.validate()
        if extent <= 0 or not np.isfinite(extent):
            raise ValueError(f'workspace extent must be positive, got {extent}')
        if len(cfg.kappa) not in (1, n_motors):
            raise ConfigError(f'kappa: {len(cfg.kappa)} values for {n_motors} joints '
                              '(give one value or one per joint)')
        self.cfg = cfg
        self.variant = Variant.parse(cfg.variant)
        self.n_motors = n_motors
        self.extent = float(extent)
        self.n_views = int(n_views)
        self.scale = None if scale is None else np.asarray(scale, dtype=np.float64)
        self.metric = metric
        self.kappa = np.broadcast_to(np.asarray(cfg.kappa, dtype=np.float64), (n_motors,)).copy()
        self.rng = np.random.default_rng(cfg.seed)
        self.cset = CerebellarSet.random(cfg.neurons, self.rng)
        # keyed in the same units as delta, so that the tolerance is a fraction like delta
        self.memory = TaskMemory(n_motors, tolerance=cfg.task_tolerance * self.unit)
        self.clip_count = 0  # commands V_s + v_c that left [0, 1] and were clipped
        # jacobian_best: (d, m) estimate of dp/du in the measuring space, None until a
        # movement was seen (carried over tasks: the last task's estimate is the best start)
        self.jacobian: np.ndarray | None = None

    @property
    def unit(self) -> float:
        """Distance between points that is a delta of 1 (the extent; RMS over cameras)."""
        return self.extent * (1.0 if self.metric is not None else np.sqrt(self.n_views))

    def scaled(self, r: np.ndarray) -> np.ndarray | None:
        """The point of r distances are measured between (metric, else scaled pixels)."""
        r = np.asarray(r, dtype=np.float64)
        if self.metric is not None:
            return self.metric(r)
        return r if self.scale is None else r * self.scale

    # delta (eq. 11) as a fraction of the workspace
    def delta(self, target: np.ndarray, hand: np.ndarray) -> float:
        """|r_p - r_q| / extent in the measuring units (inf if a point cannot be had)."""
        a, b = self.scaled(target), self.scaled(hand)
        if a is None or b is None:
            return float('inf')
        return float(np.linalg.norm(a - b) / self.unit)

    def kappa_for(self, delta: float) -> np.ndarray:
        """(m,) kappa^i, scaled by the error when `adaptive_kappa` (module docstring)."""
        if not self.cfg.adaptive_kappa:
            return self.kappa
        return self.kappa * self.error_scale(delta)

    def error_scale(self, delta: float) -> float:
        """delta / kappa_error_ref, clipped to [kappa_scale_min, kappa_scale_max]: how adaptive
        kappa (and jacobian_best's exploration) scale with the observed error."""
        return float(np.clip(delta / self.cfg.kappa_error_ref, self.cfg.kappa_scale_min,
                             self.cfg.kappa_scale_max))

    def correction(self, neuron: int, e: np.ndarray, kappa: np.ndarray) -> np.ndarray:
        """v_c (eq. 8), shape (m,): kappa * e * phi_c (literal), kappa * e * (2 phi_c - 1)
        (signed*) or kappa * (2 e - 1) * phi_c (bipolar*)."""
        phi = 1.0 if self.cfg.fixed_phi else self.cset.phi[neuron]
        factor = (2.0 * phi - 1.0) if self.variant.signed else phi
        projection = (2.0 * e - 1.0) if self.variant.bipolar else e
        return kappa * projection * factor

    def directed_step(self, error: np.ndarray, kappa: np.ndarray) -> np.ndarray | None:
        """(m,) the damped least-squares step J^T (J J^T + lambda I)^-1 error towards the
        target (error: (d,) target - hand in the measuring space), scaled down as a whole so
        that no joint moves more than its kappa; None without an estimate."""
        J = self.jacobian
        if J is None or not np.all(np.isfinite(error)):
            return None
        gram = J @ J.T
        lam = self.cfg.jacobian_damping * max(float(np.trace(gram)) / len(gram), 1e-12)
        step = J.T @ np.linalg.solve(gram + lam * np.eye(len(gram)), error)
        over = float(np.max(np.abs(step) / kappa))
        return step / over if over > 1.0 else step

    def learn_jacobian(self, du: np.ndarray, dp: np.ndarray) -> None:
        """Broyden's rank-one update of the estimate from one movement: command change du
        (m,) moved the hand's point by dp (d,)."""
        norm2 = float(du @ du)
        if norm2 < 1e-12 or not np.all(np.isfinite(dp)):
            return          # no movement, or the hand was not seen at one end
        if self.jacobian is None or self.jacobian.shape[0] != len(dp):
            self.jacobian = np.zeros((len(dp), len(du)))
        self.jacobian += np.outer(dp - self.jacobian @ du, du) / norm2

    def neuron_for(self, gamma: float) -> int:
        return self.cset.nearest(normalized_angle(gamma))

    def clip_command(self, command: np.ndarray) -> np.ndarray:
        """eq. 10's sum into the motor range; counted and warned, never silent."""
        clipped = np.clip(command, 0.0, 1.0)
        if not np.array_equal(clipped, command):
            self.clip_count += 1
            if self.clip_count == 1 or self.clip_count % 100 == 0:
                log.warning('V_s + v_c left [0, 1] and was clipped (%d times so far): %s',
                            self.clip_count, np.round(command, 3).tolist())
        return clipped

    def begin(self, target: np.ndarray, v_s: np.ndarray) -> Practice:
        """Start (or replay) the task `target` (d,) whose map command is V_s (m,)."""
        return Practice(self, np.asarray(target, dtype=np.float64),
                        np.asarray(v_s, dtype=np.float64))


@dataclass
class Movement:
    """One practice movement: from `start` to `goal`, both (m,) commands."""

    start: np.ndarray
    goal: np.ndarray
    neuron: int
    e: np.ndarray


class Practice:
    """Practice of one task: propose movements, check points q, store on success.

    Loop per iteration: bring the arm to `start_command()`, observe gamma and delta there ->
    `next_goal(gamma, delta)` -> run the movement start -> goal, calling `check(hand)` at
    every point q (stop when it returns True) -> `finish(reached, fraction, command, delta)`.
    """

    def __init__(self, cb: Cerebellum, target: np.ndarray, v_s: np.ndarray) -> None:
        if v_s.shape != (cb.n_motors,):
            raise ValueError(f'V_s must have shape ({cb.n_motors},), got {v_s.shape}')
        self.cb = cb
        self.target = target
        self.v_s = v_s
        self.key = self._point(target)
        self.stored = None if self.key is None or not cb.cfg.memory else \
            cb.memory.lookup(self.key)
        self.iterations = 0
        self.reached = False
        self.base = v_s.copy()            # where the last movement ended
        self.best_delta = np.inf          # the closest settled posture so far (signed_best)
        self.best_command = v_s.copy()
        self._move: Movement | None = None
        self._first_neuron: int | None = None
        self._start_point: np.ndarray | None = None   # the hand's point at the movement's start

    @property
    def delta_hat(self) -> float:
        return self.cb.cfg.delta_hat

    def retarget(self, target: np.ndarray) -> None:
        """The same task's target, better known (the mean of more frames): psi, the directed
        step and what is stored on success use it from now on."""
        self.target = np.asarray(target, dtype=np.float64)
        key = self._point(self.target)
        if key is not None:
            self.key = key

    def start_command(self) -> np.ndarray:
        """(m,) where the next movement starts: V_s (restarting variants and a stored task),
        the last end point (accumulating) or the best one so far (`signed_best`)."""
        variant = self.cb.variant
        if self.stored is not None or not variant.accumulating:
            return self.v_s
        return self.best_command if variant.keeps_best else self.base

    def next_goal(self, gamma: float, delta: float, hand: np.ndarray | None = None) -> Movement:
        """The next movement, from gamma (rad) and delta (fraction of the workspace) observed
        with the arm at `start_command()` (and the hand's r there, which `jacobian_best`
        steps from and learns with). A stored task replays V_s + its stored correction;
        otherwise a new uniform deviate e (eq. 9) and eq. 8, 10."""
        cb = self.cb
        self.iterations += 1
        start = self.start_command().copy()
        self._note(delta, start)
        self._start_point = self._point(hand)
        if self.stored is not None:
            goal = cb.clip_command(self.v_s + self.stored.correction)
            self._move = Movement(start, goal, self.stored.neuron, self.stored.e)
            return self._move
        neuron = cb.neuron_for(gamma)
        if self._first_neuron is None:
            self._first_neuron = neuron
        e = cb.rng.uniform(0.0, 1.0, cb.n_motors)
        v_c = cb.correction(neuron, e, cb.kappa_for(delta))
        if cb.variant.directed:
            step = None if self._start_point is None or self.key is None else \
                cb.directed_step(self.key - self._start_point, cb.kappa)
            if step is not None:
                scale = cb.error_scale(delta) if np.isfinite(delta) else 1.0
                v_c = step + cb.cfg.explore * scale * cb.correction(neuron, e, cb.kappa)
        self._move = Movement(start, cb.clip_command(start + v_c), neuron, e)
        return self._move

    def check(self, hand: np.ndarray) -> bool:
        """psi at a point q (eq. 11-12): True when delta <= delta-hat (less the stop margin):
        stop the movement."""
        return self.cb.delta(self.target, hand) <= (1.0 - self.cb.cfg.stop_margin) * self.delta_hat

    def finish(self, reached: bool, fraction: float, command: np.ndarray,
               delta: float | None = None, hand: np.ndarray | None = None) -> None:
        """End of one movement: `command` (m,) is where it stopped (the goal unless psi = 1),
        `fraction` in [0, 1] how far along the path, `delta` the error observed there once
        settled and `hand` the hand's r there (both optional). On success the task is stored
        (eq. 9)."""
        if self._move is None:
            raise RuntimeError('finish() without next_goal()')
        move, self._move = self._move, None
        command = np.asarray(command, dtype=np.float64)
        self.base = command.copy()
        end_point = self._point(hand)
        if self.cb.variant.directed and self._start_point is not None and end_point is not None:
            dp = end_point - self._start_point
            # a movement shorter than half of delta-hat is mostly observation noise: learning
            # from it would turn the estimate (continued practice to a small delta-hat)
            if np.linalg.norm(dp) >= self.cb.cfg.learn_min_delta * self.delta_hat * self.cb.unit:
                self.cb.learn_jacobian(command - move.start, dp)
        if delta is not None:
            self._note(delta, command)
        if not reached:
            if self.stored is not None:   # the stored correction no longer works: practise
                self.stored = None
            return
        self.reached = True
        if self.key is None or not self.cb.cfg.memory:
            return          # no point in the measuring space (not storable), or no memory
        self.cb.memory.store(TaskEntry(
            target=self.key,
            neuron=move.neuron if self._first_neuron is None else self._first_neuron,
            e=np.clip(move.e * float(np.clip(fraction, 0.0, 1.0)), 0.0, 1.0),
            correction=command - self.v_s))

    def _point(self, r: np.ndarray | None) -> np.ndarray | None:
        """The point of r (a target's or the hand's) in the measuring space (None if it
        cannot be had)."""
        if r is None:
            return None
        point = self.cb.scaled(r)
        return None if point is None else np.asarray(point, dtype=np.float64)

    def _note(self, delta: float, command: np.ndarray) -> None:
        if delta < self.best_delta:
            self.best_delta = float(delta)
            self.best_command = command.copy()
