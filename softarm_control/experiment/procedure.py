"""The experiment over the graph, without ROS: phases, settling, scoring, results files.

`experiment_node` drives the other nodes through their services and topics and feeds what it
observes here; everything that decides or computes lives in this module so that it is
tested without processes:

- `ExperimentConfig` (`softarm_control.params.experiment`): the `experiment` node's parameters.
- `PhaseClock`: the phase state machine (start -> untrained -> babble -> basic -> practice
  -> done, `untrained` optional), with wall and simulated time spent in each phase.
- `SettleDetector`: "the arm has settled" from joint_states in *message* time (sim time when
  the simulator runs), never from wall-clock sleeps, so a simulator running faster than real
  time is followed, not assumed.
- `WorkspaceTracker`: hand positions seen while babbling -> the workspace extent
  (docs/design.md: largest side of their bounding box, ground truth).
- `TargetResult`, `ExperimentResults`: per-target errors (% of extent) for the untrained map,
  the basic map and the cerebellar stage, practice iterations, and the summary table; written
  as `results.json` and `results.md` (temp file + rename: no half-written results).
- `run_experiment`: the phases in order over a `GraphPort` (the blocking calls the node
  implements with services and topics).
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from softarm_control.experiment.scoring import ErrorSummary, workspace_extent
from softarm_control.params.experiment import ExperimentConfig
from softarm_core import atomic_write

RESULTS_JSON = 'results.json'
RESULTS_MD = 'results.md'
#: What an interrupted run needs to continue (`resume: true`): the untrained baseline and the
#: phase times so far, and one line per babbling step with the hand reached (workspace).
RESUME_JSON = 'resume.json'
BABBLE_LOG = 'babble_workspace.csv'


# --- phases ----------------------------------------------------------------------------------

class Phase(str, enum.Enum):
    START = 'start'
    UNTRAINED = 'untrained'   # reach with the map as initialized (baseline)
    BABBLE = 'babble'         # the map learns from random movements
    BASIC = 'basic'           # reach with the trained map, cerebellar stage off
    CORRECTED = 'corrected'   # reach with local linear maps and visually guided corrections
    PRACTICE = 'practice'     # reach with the cerebellar stage, practicing to delta-hat
    DONE = 'done'


_ORDER = list(Phase)
_OPTIONAL = {Phase.UNTRAINED, Phase.CORRECTED, Phase.PRACTICE}


class PhaseError(RuntimeError):
    """A phase was entered out of order."""


class PhaseClock:
    """Forward-only phase sequence; records wall and sim seconds spent in each phase."""

    def __init__(self, wall_s: float, sim_ns: int) -> None:
        self.phase = Phase.START
        self._since = (wall_s, sim_ns)
        self.wall_s: dict[str, float] = {}
        self.sim_s: dict[str, float] = {}

    def enter(self, phase: Phase, wall_s: float, sim_ns: int) -> None:
        here, there = _ORDER.index(self.phase), _ORDER.index(phase)
        skipped = _ORDER[here + 1:there]
        if there <= here or any(p not in _OPTIONAL for p in skipped):
            raise PhaseError(f'cannot go from phase {self.phase.value!r} to {phase.value!r}')
        if self.phase is not Phase.START:
            self.wall_s[self.phase.value] = wall_s - self._since[0]
            self.sim_s[self.phase.value] = (sim_ns - self._since[1]) / 1e9
        self.phase = phase
        self._since = (wall_s, sim_ns)


# --- settling --------------------------------------------------------------------------------

class SettleDetector:
    """Settled once every |joint velocity| < `velocity` for `hold_ns` of message time.

    Only samples stamped after `arm(since_ns)` count, so a stale "settled" from before a new
    command cannot end a movement that has not started.
    """

    def __init__(self, velocity: float, hold_ns: int) -> None:
        if not velocity > 0 or hold_ns < 0:
            raise ValueError(f'velocity {velocity} must be > 0 and hold_ns {hold_ns} >= 0')
        self.velocity = float(velocity)
        self.hold_ns = int(hold_ns)
        self._since_ns = 0
        self._still_from: int | None = None

    def arm(self, since_ns: int) -> None:
        self._since_ns = int(since_ns)
        self._still_from = None

    def update(self, stamp_ns: int, velocities: np.ndarray) -> bool:
        """velocities (m,) rad/s at `stamp_ns`; True when settled."""
        if stamp_ns < self._since_ns:
            return False
        if np.max(np.abs(velocities), initial=0.0) >= self.velocity:
            self._still_from = None
            return False
        if self._still_from is None:
            self._still_from = int(stamp_ns)
        return stamp_ns - self._still_from >= self.hold_ns


# --- workspace -------------------------------------------------------------------------------

class WorkspaceTracker:
    """Hand positions reached while babbling: ground truth (world, m) for scoring, and the
    detector's pixels (all cameras side by side) for the corrector's delta-hat reference.

    With a `log` path, `record` also appends one line per babbling step to it (`step, x, y, z`
    and the pixels if every camera saw the hand), so an interrupted run can `resume` the
    workspace it had measured up to the step its map was autosaved at."""

    def __init__(self, log: str | Path | None = None, first_step: int = 0) -> None:
        self._points: list[np.ndarray] = []
        self._pixels: list[np.ndarray] = []
        self.log = None if log is None else Path(log)
        self.next_step = int(first_step)

    def record(self, hand_xyz: np.ndarray | None, pixels: np.ndarray | None) -> None:
        """Where babbling step `next_step` took the hand: (3,) world m (None: not known) and
        (2 * n_cameras,) pixels (None: not seen in every camera)."""
        if hand_xyz is not None:
            self.add(hand_xyz)
        if pixels is not None:
            self.add_pixels(pixels)
        if self.log is not None:
            row = [] if hand_xyz is None else np.asarray(hand_xyz, dtype=np.float64).ravel()
            px = [] if pixels is None else np.asarray(pixels, dtype=np.float64).ravel()
            if len(row) == 3:
                # One short line per step, flushed: a crash loses at most the line in flight,
                # which a resume skips (see `resume`).
                with open(self.log, 'a') as f:
                    f.write(','.join([str(self.next_step), *(repr(float(v)) for v in row),
                                      *(repr(float(v)) for v in px)]) + '\n')
        self.next_step += 1

    @classmethod
    def resume(cls, log: str | Path, steps: int) -> WorkspaceTracker:
        """The tracker of the first `steps` babbling steps in `log` (a missing file: none);
        the log is rewritten to just those lines (the steps after the map's autosave are done
        again), and later `record`s continue it at step `steps`."""
        log = Path(log)
        tracker = cls(log, first_step=steps)
        kept: list[str] = []
        try:
            lines = log.read_text().splitlines()
        except FileNotFoundError:
            lines = []
        for line in lines:
            try:
                values = [float(v) for v in line.split(',')]
            except ValueError:
                continue                     # a line cut short by the crash
            if len(values) < 4 or not 0 <= values[0] < steps or len(values) % 2:
                continue
            tracker.add(np.array(values[1:4]))
            if len(values) > 4:
                tracker.add_pixels(np.array(values[4:]))
            kept.append(line)
        atomic_write.write_text(log, ''.join(f'{line}\n' for line in kept))
        return tracker

    def add_pixels(self, uv: np.ndarray) -> None:
        """uv (2 * n_cameras,): the hand in every camera, pixels, camera order."""
        row = np.asarray(uv, dtype=np.float64).ravel()
        if np.isfinite(row).all() and (not self._pixels or row.size == self._pixels[0].size):
            self._pixels.append(row)

    @property
    def pixels(self) -> np.ndarray:
        """(n, 2 * n_cameras) pixels."""
        return np.array(self._pixels)

    @property
    def extent_px(self) -> float | None:
        """Largest side of the box of the hand pixels (None with fewer than 2 samples): the
        workspace extent in the controller's observation space, as the corrector defines it."""
        if len(self._pixels) < 2:
            return None
        px = self.pixels
        return float((px.max(axis=0) - px.min(axis=0)).max())

    def add(self, hand_xyz: np.ndarray) -> None:
        p = np.asarray(hand_xyz, dtype=np.float64).reshape(3)
        if np.isfinite(p).all():
            self._points.append(p)

    def __len__(self) -> int:
        return len(self._points)

    @property
    def points(self) -> np.ndarray:
        """(n, 3) world, m."""
        return np.array(self._points).reshape(-1, 3)

    @property
    def extent_m(self) -> float:
        """Largest side of the bounding box (ValueError before the hand has moved)."""
        return workspace_extent(self.points)


# --- results ---------------------------------------------------------------------------------

STAGES = ('untrained', 'basic', 'corrected', 'cerebellar')


@dataclass
class TargetResult:
    """One test target. Distances hand-target are kept in m (ground truth) and turned into
    % of the workspace extent at the end, since the extent is only known after babbling (and
    the untrained baseline is reached before). None: that stage did not run or timed out."""

    index: int
    target: list[float]                                 # (3,) world, m
    untrained_m: float | None = None
    basic_m: float | None = None
    corrected_m: float | None = None                    # with K visually guided corrections
    cerebellar_m: float | None = None
    practice_iterations: int | None = None
    practice_success: bool | None = None               # as the corrector reported it
    # practice learning curve: (iteration, distance m) at the end of each iteration
    curve_m: list[tuple[int, float]] = field(default_factory=list)

    def error_pct(self, stage: str, extent_m: float) -> float | None:
        d = getattr(self, f'{stage}_m')
        return None if d is None else 100.0 * d / extent_m


def _summary(values: list[float | None]) -> dict[str, float | int]:
    arr = np.array([np.nan if v is None else v for v in values], dtype=np.float64)
    return ErrorSummary.of(arr).as_dict()


def _finite_or_none(x: float | None) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


@dataclass
class ExperimentResults:
    """Everything `results.json` holds; `summary()` is the table."""

    arm: str
    steps: int
    seed: int
    mode: str                              # 'graph' (nodes over DDS) or 'in-process'
    workspace_extent_m: float
    targets: list[TargetResult]
    phase_wall_s: dict[str, float] = field(default_factory=dict)
    phase_sim_s: dict[str, float] = field(default_factory=dict)
    babble_steps_seen: int = 0
    workspace_extent_px: float | None = None
    delta_hat: float | None = None         # the corrector's threshold (from its reports)
    notes: list[str] = field(default_factory=list)
    # False until the last phase is done: results written on the way (`run_experiment`'s
    # checkpoint) or by a run that failed or was stopped are the results so far
    complete: bool = False
    scored_by: str = 'simulator'           # 'simulator' (ground truth) or 'cameras'
    ground_truth: dict | None = None       # cameras + emulated drive: the true errors beside

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ExperimentResults:
        """Inverse of `to_dict` (reads back a results.json)."""
        try:
            fields = {f.name for f in dataclasses.fields(TargetResult)}
            targets = [TargetResult(**{k: v for k, v in t.items() if k in fields})
                       for t in data['targets']]
            for t in targets:
                t.curve_m = [(int(i), float(d)) for i, d in t.curve_m]
            return cls(data['arm'], int(data['steps']), int(data['seed']), data['mode'],
                       float(data['workspace_extent_m']), targets,
                       phase_wall_s=dict(data['phase_wall_s']),
                       phase_sim_s=dict(data['phase_sim_s']),
                       babble_steps_seen=int(data['babble_steps_seen']),
                       workspace_extent_px=data.get('workspace_extent_px'),
                       delta_hat=data.get('delta_hat'),
                       notes=list(data['notes']), complete=bool(data.get('complete', True)),
                       scored_by=str(data.get('scored_by', 'simulator')),
                       ground_truth=data.get('ground_truth'))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f'not a results file of this experiment ({exc!r})') from None

    @classmethod
    def read(cls, run_dir: str | Path) -> ExperimentResults:
        path = Path(run_dir) / RESULTS_JSON
        try:
            return cls.from_dict(json.loads(path.read_text()))
        except FileNotFoundError:
            raise ValueError(f'{path}: no results to continue from (run stage map first)') from None
        except json.JSONDecodeError as exc:
            raise ValueError(f'{path}: not valid JSON ({exc})') from None

    def errors_pct(self, stage: str) -> list[float | None]:
        """Per target, the error of `stage` ('untrained', 'basic', 'cerebellar') in %."""
        return [t.error_pct(stage, self.workspace_extent_m) for t in self.targets]

    def curve_pct(self, target: TargetResult) -> list[tuple[int, float]]:
        return [(i, 100.0 * d / self.workspace_extent_m) for i, d in target.curve_m]

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {'arm': self.arm, 'mode': self.mode, 'steps': self.steps,
                               'targets': len(self.targets),
                               'workspace_extent_m': self.workspace_extent_m}
        for stage in STAGES:
            vals = self.errors_pct(stage)
            if any(v is not None for v in vals):
                out[stage] = _summary(vals)
        iters = [t.practice_iterations for t in self.targets if t.practice_iterations is not None]
        if iters:
            out['practice'] = {
                'median_iterations': float(np.median(iters)),
                'p90_iterations': float(np.percentile(iters, 90)),
                **self.practice_success(),
            }
        out['wall_s'] = float(sum(self.phase_wall_s.values()))
        return out

    def practice_success(self) -> dict[str, float | None]:
        """Shares of all targets: `success_rate` by the scoring, not the corrector
        (cerebellar_m / extent within delta-hat: simulator ground truth, or the triangulated
        hand when `scored_by` is 'cameras'; a target not practised or not scored fails; None
        without a delta-hat),
        `success_at_0_iterations` (those the map alone put there: no practice movement) and
        `observed_success_rate` (the corrector's psi = 1)."""
        n = len(self.targets)
        observed = sum(bool(t.practice_success) for t in self.targets)
        out: dict[str, float | None] = {'success_rate': None, 'success_at_0_iterations': None,
                                        'observed_success_rate': observed / n if n else None}
        if self.delta_hat is None or not n or not self.workspace_extent_m > 0:
            return out
        ok = [t.cerebellar_m is not None and t.cerebellar_m <= self.delta_hat *
              self.workspace_extent_m for t in self.targets]
        out['success_rate'] = sum(ok) / n
        out['success_at_0_iterations'] = sum(
            o and t.practice_iterations == 0 for o, t in zip(ok, self.targets)) / n
        return out

    def to_dict(self) -> dict[str, Any]:
        return {'summary': self.summary(), 'arm': self.arm, 'steps': self.steps,
                'seed': self.seed, 'mode': self.mode,
                'workspace_extent_m': self.workspace_extent_m,
                'babble_steps_seen': self.babble_steps_seen,
                'workspace_extent_px': self.workspace_extent_px,
                'delta_hat': self.delta_hat,
                'phase_wall_s': self.phase_wall_s, 'phase_sim_s': self.phase_sim_s,
                'notes': self.notes, 'complete': self.complete, 'scored_by': self.scored_by,
                'ground_truth': self.ground_truth,
                'targets': [{**asdict(t), **{f'{stage}_error_pct': t.error_pct(
                    stage, self.workspace_extent_m) for stage in STAGES}}
                    for t in self.targets]}

    # --- tables ----------------------------------------------------------------------------

    def table_rows(self) -> list[list[str]]:
        """Header + one row per target + the mean, as strings."""
        def pct(v: float | None) -> str:
            return '-' if v is None else f'{v:.2f}'
        head = ['target', 'untrained %', 'basic %', 'corrected %', 'cerebellar %', 'iterations',
                'reached (ground truth)', 'observed psi = 1']
        rows = [head]
        extent = self.workspace_extent_m

        def yes(v: bool | None) -> str:
            return '-' if v is None else ('yes' if v else 'no')

        def share(v: float | None) -> str:
            return '-' if v is None else f'{100 * v:.0f}%'
        for t in self.targets:
            truth = None if self.delta_hat is None or t.cerebellar_m is None else \
                t.cerebellar_m <= self.delta_hat * extent
            rows.append([str(t.index), *(pct(t.error_pct(st, extent)) for st in STAGES),
                         '-' if t.practice_iterations is None else str(t.practice_iterations),
                         yes(truth), yes(t.practice_success)])
        s = self.summary()
        practice = s.get('practice', {})
        rows.append(['mean',
                     *(pct(_finite_or_none(s[k]['mean_error_pct'])) if k in s else '-'
                       for k in STAGES),
                     f"median {practice['median_iterations']:.0f}" if practice else '-',
                     share(practice.get('success_rate')),
                     share(practice.get('observed_success_rate'))])
        return rows

    def markdown(self) -> str:
        rows = self.table_rows()
        lines = [f'# Reach error, {self.arm} ({self.mode}), {self.steps} babbling steps, '
                 f'seed {self.seed}', '',
                 f'Error in % of the workspace extent ({self.workspace_extent_m:.3f} m, '
                 'largest side of the box of hand positions reached while babbling; '
                 + ('simulator ground truth).' if self.scored_by == 'simulator' else
                    f'scored by the {self.scored_by}: triangulated hand and targets).'), '',
                 '| ' + ' | '.join(rows[0]) + ' |',
                 '|' + '---|' * len(rows[0])]
        lines += ['| ' + ' | '.join(r) + ' |' for r in rows[1:]]
        s = self.summary()
        truth = self.ground_truth or {}
        lines.append('')
        for label, table in (('', s), ('ground truth (emulator), ', truth)):
            for stage in STAGES:
                if stage in table:
                    e = table[stage]
                    lines.append(f'- {label}{stage}: mean {e["mean_error_pct"]:.2f}%, median '
                                 f'{e["median_error_pct"]:.2f}%, p95 {e["p95_error_pct"]:.2f}% '
                                 f'({e["scored_targets"]} targets scored)')
            if label and truth:
                lines.append(f'- ground truth workspace extent {truth["workspace_extent_m"]:.3f} m '
                             '(true hands of the babbling steps the cameras observed)')
        if 'practice' in s:
            p = s['practice']
            def share(key: str) -> str:
                return '-' if p[key] is None else f'{100 * p[key]:.0f}%'
            lines.append(f"- practice: median {p['median_iterations']:.0f} iterations, p90 "
                         f"{p['p90_iterations']:.0f}, within delta-hat by ground truth: "
                         f"{share('success_rate')} ({share('success_at_0_iterations')} at 0 "
                         f"iterations), observed psi = 1: {share('observed_success_rate')}")
        if self.phase_wall_s:
            lines.append('- wall time per phase: ' + ', '.join(
                f'{k} {v:.0f} s' for k, v in self.phase_wall_s.items()))
        lines += [f'- note: {n}' for n in self.notes]
        if not self.complete:
            lines.append('- INCOMPLETE: the run ended before its last phase; these are the '
                         'results so far')
        return '\n'.join(lines) + '\n'

    def text_table(self) -> str:
        rows = self.table_rows()
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        fmt = '  '.join(f'{{:>{w}}}' for w in widths)
        out = [fmt.format(*rows[0]), '  '.join('-' * w for w in widths)]
        out += [fmt.format(*r) for r in rows[1:-1]]
        out += ['  '.join('-' * w for w in widths), fmt.format(*rows[-1])]
        return '\n'.join(out)

    def write(self, run_dir: str | Path) -> dict[str, Path]:
        """results.json and results.md in `run_dir`, each written to a temp file and renamed."""
        run_dir = Path(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        out = {'json': run_dir / RESULTS_JSON, 'markdown': run_dir / RESULTS_MD}
        atomic_write.write_text(out['json'], json.dumps(self.to_dict(), indent=2, default=_jsonable) + '\n')
        atomic_write.write_text(out['markdown'], self.markdown())
        return out


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f'not JSON serializable: {type(obj).__name__}')


def distance_m(hand_xyz: np.ndarray, target_xyz: np.ndarray) -> float:
    """Ground-truth distance hand-target, m."""
    return float(np.linalg.norm(np.asarray(hand_xyz, dtype=np.float64)
                                - np.asarray(target_xyz, dtype=np.float64)))


# --- the procedure ---------------------------------------------------------------------------

@dataclass
class ReachOutcome:
    """Ground truth after a movement: hand and target (3,) world m, and whether the arm
    settled (False: scored at the timeout)."""

    hand: np.ndarray
    target: np.ndarray
    settled: bool = True


@dataclass
class PracticeReport:
    """The cerebellar stage on one target, as the corrector reported it, plus ground truth."""

    hand: np.ndarray
    target: np.ndarray
    iterations: int
    success: bool                  # the corrector's psi = 1 (observed, not ground truth)
    curve_m: list[tuple[int, float]] = field(default_factory=list)  # ground truth per iteration
    delta_hat: float | None = None  # the corrector's threshold, fraction of the extent


class GraphPort(Protocol):
    """What the procedure needs from the graph (blocking calls). `experiment_node` implements
    it over services and topics; tests implement it in-process."""

    def sim_time_ns(self) -> int: ...

    def set_babble(self, on: bool) -> None: ...

    def set_cerebellar(self, on: bool) -> None: ...

    def prime_map(self) -> None:
        """Have the controller make a fresh, untrained map, for the baseline (no babbling
        step: nothing learned)."""

    def babble(self, steps: int, workspace: WorkspaceTracker) -> int:
        """Switch the map to babbling for `steps` movements and back to reaching, feeding
        the hands reached into `workspace`; returns the number of steps completed."""

    def save_map(self) -> str: ...

    def set_corrector_extent(self, extent_px: float, extent_m: float) -> None:
        """Give the corrector the workspace extent measured while babbling, without
        restarting it: in the images (px) and in the world (m, the box of the hands the
        experiment tracked). With two or more cameras the corrector judges delta between
        triangulated points against `extent_m`, as the in-process practice does; with one
        camera in the image against `extent_px`."""

    def reach(self, target: np.ndarray) -> ReachOutcome: ...

    def set_corrected(self, on: bool) -> None:
        """Switch the map's reach to K visually guided corrections (on) or V_s (off)."""

    def reach_corrected(self, target: np.ndarray) -> ReachOutcome:
        """Place the target, switch the map's corrected reach on for it, wait for that reach
        to report it is done, and score where the arm settles (the reach stays on after)."""

    def practice(self, target: np.ndarray) -> PracticeReport: ...


@dataclass
class BabbleResume:
    """Where an interrupted run continues: the results before babbling (untrained baseline,
    phase times, notes; from resume.json), the babbling steps the map file holds, and the
    workspace measured over those steps."""

    results: ExperimentResults
    steps_done: int
    workspace: WorkspaceTracker

    @staticmethod
    def write_checkpoint(run_dir: str | Path, results: ExperimentResults) -> Path:
        """resume.json: the results so far (before babbling), atomically."""
        return atomic_write.write_text(Path(run_dir) / RESUME_JSON, json.dumps(
            results.to_dict(), indent=2, default=_jsonable) + '\n')

    @classmethod
    def load(cls, cfg: ExperimentConfig, targets: np.ndarray,
             steps_done: int) -> BabbleResume | None:
        """The resume point in cfg.run_dir, None if the run never got to babbling (then it
        starts over). ValueError if the checkpoint is of another experiment."""
        path = Path(cfg.run_dir) / RESUME_JSON
        if not path.is_file():
            return None
        try:
            results = ExperimentResults.from_dict(json.loads(path.read_text()))
        except json.JSONDecodeError as exc:
            raise ValueError(f'{path}: not valid JSON ({exc})') from None
        known = np.array([t.target for t in results.targets])
        if (results.arm, results.steps, results.seed) != (cfg.arm, cfg.steps, cfg.seed) or \
                known.shape != np.shape(targets) or not np.allclose(known, targets, atol=1e-9):
            raise ValueError(f'{path}: a checkpoint of another experiment (arm {results.arm}, '
                             f'{results.steps} steps, seed {results.seed}, '
                             f'{len(results.targets)} targets)')
        if not 0 <= steps_done <= cfg.steps:
            raise ValueError(f'the map file holds {steps_done} babbling steps, this run has '
                             f'{cfg.steps}')
        workspace = WorkspaceTracker.resume(Path(cfg.run_dir) / BABBLE_LOG, steps_done)
        return cls(results, steps_done, workspace)


def run_experiment(cfg: ExperimentConfig, port: GraphPort, targets: np.ndarray,
                   wall_clock: Callable[[], float], say: Callable[[str], None],
                   previous: ExperimentResults | None = None,
                   resume: BabbleResume | None = None,
                   checkpoint_dir: str | Path | None = None,
                   checkpoint: Callable[[ExperimentResults], None] = lambda results: None,
                   ) -> ExperimentResults:
    """The phases of `cfg.stage` over `port`: untrained baseline (optional), babbling, basic
    reaches (stages all, map); cerebellar practice (stages all, practice: continuing
    `previous`, which must be of the same targets). targets (n, 3) world, m. With `resume`,
    babbling continues at `resume.steps_done` (the baseline is not reached again). With
    `checkpoint_dir`, the results so far go to resume.json there before babbling, and every
    babbling step's hand to its babble_workspace.csv (what `BabbleResume.load` reads).
    `checkpoint(results)` gets the results so far (complete False) after every target scored
    and after babbling, so that a run that dies keeps what it measured."""
    clock = PhaseClock(wall_clock(), port.sim_time_ns())
    if cfg.stage == 'practice':
        if previous is None:
            raise ValueError('stage practice continues a stage map run: no previous results')
        known = np.array([t.target for t in previous.targets])
        if known.shape != np.shape(targets) or not np.allclose(known, targets, atol=1e-9):
            raise ValueError('the previous results are of other targets (another seed or arm?)')
        results = previous
        results.complete = False
        clock.phase = Phase.BASIC        # continue where stage map ended
    else:
        results = ExperimentResults(cfg.arm, cfg.steps, cfg.seed, 'graph', float('nan'),
                                    [TargetResult(i, [float(x) for x in t])
                                     for i, t in enumerate(targets)])
    records = results.targets

    def enter(phase: Phase) -> None:
        clock.enter(phase, wall_clock(), port.sim_time_ns())
        say(f'phase {phase.value}')

    def reach_all(stage: str) -> None:
        for rec, target in zip(records, targets):
            out = port.reach_corrected(target) if stage == 'corrected' else port.reach(target)
            setattr(rec, f'{stage}_m', distance_m(out.hand, out.target))
            if not out.settled:
                results.notes.append(f'{stage} reach of target {rec.index} scored before the '
                                     f'arm settled ({cfg.reach_timeout_s:g} s sim timeout)')
            say(f'{stage} target {rec.index + 1}/{len(records)}: '
                f'{1000 * getattr(rec, f"{stage}_m"):.1f} mm')
            checkpoint(results)

    if cfg.stage != 'practice':
        port.set_cerebellar(False)
        if resume is not None:
            results = resume.results
            records = results.targets
            say(f'resuming at babbling step {resume.steps_done} of {cfg.steps} '
                f'({len(resume.workspace)} workspace samples kept)')
            results.notes.append(f'resumed at babbling step {resume.steps_done}')
        elif cfg.score_untrained:
            enter(Phase.UNTRAINED)
            port.prime_map()
            reach_all('untrained')
        enter(Phase.BABBLE)
        done = 0 if resume is None else resume.steps_done
        if checkpoint_dir is not None and resume is None:
            results.phase_wall_s.update(clock.wall_s)      # the baseline's, kept on resume
            results.phase_sim_s.update(clock.sim_s)
            BabbleResume.write_checkpoint(checkpoint_dir, results)
            (Path(checkpoint_dir) / BABBLE_LOG).unlink(missing_ok=True)
        workspace = resume.workspace if resume is not None else WorkspaceTracker(
            None if checkpoint_dir is None else Path(checkpoint_dir) / BABBLE_LOG)
        new = port.babble(cfg.steps - done, workspace) if done < cfg.steps else 0
        results.babble_steps_seen = done + new
        results.workspace_extent_m = workspace.extent_m
        results.workspace_extent_px = workspace.extent_px
        say(f'babbling done: {results.babble_steps_seen} steps, workspace '
            f'{results.workspace_extent_m:.3f} m; ' + port.save_map())
        checkpoint(results)
        enter(Phase.BASIC)
        reach_all('basic')
        if cfg.corrected:
            enter(Phase.CORRECTED)
            reach_all('corrected')       # each reach switches the corrected reach on
            port.set_corrected(False)    # the cerebellar stage starts from V_s (the paper)
    if cfg.stage != 'map':
        if results.workspace_extent_px is None:
            raise ValueError('no workspace extent in pixels after babbling (was the hand never '
                             'seen by every camera?): the corrector has no delta-hat reference')
        port.set_corrector_extent(results.workspace_extent_px, results.workspace_extent_m)
        enter(Phase.PRACTICE)
        port.set_cerebellar(True)
        for rec, target in zip(records, targets):
            rep = port.practice(target)
            rec.cerebellar_m = distance_m(rep.hand, rep.target)
            rec.practice_iterations = rep.iterations
            rec.practice_success = rep.success
            if rep.delta_hat is not None:
                results.delta_hat = rep.delta_hat
            rec.curve_m = list(rep.curve_m)
            say(f'practice target {rec.index + 1}/{len(records)}: {rep.iterations} iterations, '
                f'{"reached" if rep.success else "not reached"}, {1000 * rec.cerebellar_m:.1f} mm')
            checkpoint(results)
        port.set_cerebellar(False)
    enter(Phase.DONE)
    # A continued run re-entered from 'basic' without running it: keep stage map's figure.
    ran = [p for p in clock.wall_s if not (cfg.stage == 'practice' and p == Phase.BASIC.value)]
    results.phase_wall_s.update({p: clock.wall_s[p] for p in ran})
    results.phase_sim_s.update({p: clock.sim_s[p] for p in ran})
    results.complete = True
    return results
