"""The experiment scored by the cameras, for the real arm (pure: numpy, no rclpy).

A real arm has no ground truth and, for an unattended run, no target to place. So
(`ExperimentConfig.scoring: cameras`):

- Virtual targets: held-out random motor commands (their own seed stream, never a babbling
  command) are executed before anything is learned; where the cameras see the hand once the
  arm has settled is a target the arm can reach by construction. Its pixels are given to
  the controllers in place of `camera/<cam>/target_px`, its triangulated point is the target.
- Scoring: the hand the stereo cameras triangulate (`visual/hand`) against that point, in mm
  and in % of the workspace the cameras observed while babbling.
- Ground truth beside, when there is one (the emulated drive's scene file): the same reaches
  scored by the true hand and the true target, in % of the true workspace, so the camera
  scoring itself is checked (`TruthLog`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from softarm_control.experiment.procedure import STAGES, WorkspaceTracker, _summary, distance_m
from softarm_core.atomic_write import write_text

SCORED_BY = {'sim': 'simulator', 'cameras': 'cameras'}
VIRTUAL_TARGETS = 'virtual_targets.json'   # in the run directory: stage practice reuses them


@dataclass
class VirtualTarget:
    command: np.ndarray                 # (n_motors,) the held-out motor command
    pixels: dict[str, np.ndarray]       # camera -> (2,) the hand's pixels there
    point: np.ndarray                   # (3,) world m, triangulated by the cameras
    truth: np.ndarray | None = None     # (3,) world m, the true hand (emulator), if known


def save_virtual_targets(path: str | Path, targets: list[VirtualTarget]) -> Path:
    return write_text(path, json.dumps([{
        'command': t.command.tolist(), 'pixels': {c: v.tolist() for c, v in t.pixels.items()},
        'point': t.point.tolist(), 'truth': None if t.truth is None else t.truth.tolist()}
        for t in targets], indent=1))


def load_virtual_targets(path: str | Path) -> list[VirtualTarget]:
    try:
        rows = json.loads(Path(path).read_text())
        return [VirtualTarget(np.array(r['command'], dtype=np.float64),
                              {c: np.array(v, dtype=np.float64) for c, v in r['pixels'].items()},
                              np.array(r['point'], dtype=np.float64),
                              None if r['truth'] is None else np.array(r['truth'], dtype=np.float64))
                for r in rows]
    except FileNotFoundError:
        raise ValueError(f'{path}: no virtual targets (run stage map first)') from None
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f'{path}: not a virtual targets file ({exc!r})') from None


def held_out_commands(rng: np.random.Generator, n_motors: int):
    """Endless random motor commands in [0, 1]^n_motors (the test targets' own stream)."""
    while True:
        yield rng.uniform(0.0, 1.0, n_motors)


def nearest(targets: list[VirtualTarget], point: np.ndarray) -> int:
    """Index of the virtual target at `point` (the procedure hands targets back as points)."""
    d = [float(np.linalg.norm(t.point - point)) for t in targets]
    i = int(np.argmin(d))
    if d[i] > 1e-9:
        raise ValueError(f'{point.tolist()} is not one of the virtual targets')
    return i


@dataclass
class TruthLog:
    """The true hand at each scored reach, by stage (the procedure's phase names; the
    practice phase scores the cerebellar stage)."""

    targets: list[np.ndarray]                       # (3,) true target per index
    hands: dict[str, dict[int, np.ndarray]] = field(default_factory=dict)   # stage -> index -> hand
    workspace: WorkspaceTracker = field(default_factory=WorkspaceTracker)

    def record(self, phase: str, index: int, hand: np.ndarray) -> None:
        stage = 'cerebellar' if phase == 'practice' else phase
        self.hands.setdefault(stage, {})[index] = np.asarray(hand, dtype=np.float64)

    def stage_errors_m(self) -> dict[str, list[float | None]]:
        """Per stage, per target, the true error (m), None where not reached."""
        n = len(self.targets)
        out: dict[str, list[float | None]] = {s: [None] * n for s in STAGES}
        for stage, hands in self.hands.items():
            for i, hand in hands.items():
                out[stage][i] = distance_m(hand, self.targets[i])
        return out


def truth_summary(errors_m: dict[str, list[float | None]], extent_m: float) -> dict:
    """{'workspace_extent_m', stage: {mean_error_pct, ...}, 'targets': per-target %}."""
    out: dict = {'workspace_extent_m': extent_m}
    for stage, vals in errors_m.items():
        pct = [None if v is None else 100.0 * v / extent_m for v in vals]
        if any(v is not None for v in pct):
            out[stage] = _summary(pct)
            out[f'{stage}_error_pct'] = pct
    return out
