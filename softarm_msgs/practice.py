"""The practice report of the cerebellar corrector: one record per event (pure, no messages).

The corrector publishes one `PracticeEvent` per event of a task on
`names.CEREBELLAR_PRACTICE` (diagnostic_msgs/DiagnosticStatus, `convert.practice_to_msg`):
- `started`: a task began (V_s sent); `delta` is inf (nothing observed yet).
- `iteration`: practice movement `iteration` ended at rest; `delta` observed there,
  `reached` whether psi = 1 (delta <= delta-hat).
- `outcome`: the task ended; `reached`, `iterations` done, the final observed `delta`,
  `replayed` (the task was in the memory: its stored correction was used).
delta is |target - hand| / workspace extent, a fraction, as the corrector observes it;
inf when the hand was out of view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from softarm_msgs.errors import MessageError

KINDS: tuple[str, ...] = ('started', 'iteration', 'outcome')


@dataclass(frozen=True)
class PracticeEvent:
    kind: str            # one of KINDS
    task: int            # the corrector's task counter, from 1
    iteration: int       # practice movements done so far in this task
    delta: float         # observed error, fraction of the workspace (inf: not observed)
    delta_hat: float     # the threshold in effect (eq. 12)
    reached: bool        # psi = 1 (iteration), the task reached (outcome); False at start
    replayed: bool       # the task was in memory
    stamp_ns: int        # the corrector's clock (ROS time, sim time under use_sim_time)

    def validate(self) -> PracticeEvent:
        """self, or MessageError naming the bad field."""
        if self.kind not in KINDS:
            raise MessageError(f'practice.kind: {self.kind!r} is not one of {list(KINDS)}')
        for key in ('task', 'iteration', 'stamp_ns'):
            if getattr(self, key) < 0:
                raise MessageError(f'practice.{key}: {getattr(self, key)} must be >= 0')
        if self.task < 1:
            raise MessageError(f'practice.task: {self.task} must be >= 1')
        if math.isnan(self.delta) or self.delta < 0:
            raise MessageError(f'practice.delta: {self.delta} must be >= 0 (inf: not observed)')
        if not (math.isfinite(self.delta_hat) and 0 < self.delta_hat < 1):
            raise MessageError(f'practice.delta_hat: {self.delta_hat} must be in (0, 1)')
        return self

    def describe(self) -> str:
        """One line for the log (and the status message)."""
        delta = f'{self.delta:.2%}' if math.isfinite(self.delta) else 'not observed'
        stored = ' (stored task: replay)' if self.replayed else ''
        if self.kind == 'started':
            return f'task {self.task}{stored}: practising to delta-hat {self.delta_hat:.2%}'
        if self.kind == 'iteration':
            ok = ' <= delta-hat' if self.reached else ''
            return f'task {self.task} practice iteration {self.iteration}: delta {delta}{ok}'
        verdict = 'reached' if self.reached else 'failed'
        return (f'task {self.task} {verdict} after {self.iteration} iteration(s){stored}: '
                f'delta {delta}')
