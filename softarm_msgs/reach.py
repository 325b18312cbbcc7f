"""The reach report of the sofm_controller: one record per finished reach (pure, no messages).

With corrected reaching on (`sofm_controller/set_corrected`), the controller publishes one
`ReachEvent` on `names.SOFM_REACH` (diagnostic_msgs/DiagnosticStatus,
`convert.reach_to_msg`) when a reach is done: its last command is sent, after `corrections`
visually guided corrections. `error` is the observed |r_target - r_hand| at the last view
(Euclidean, in r's normalized pixel units; inf when the hand was out of view or never seen).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from softarm_msgs.errors import MessageError


@dataclass(frozen=True)
class ReachEvent:
    reach: int           # the controller's reach counter, from 1
    corrections: int     # corrections sent
    error: float         # observed error at the last view (inf: not seen)
    started_ns: int      # when the reach began (its first command), the controller's clock
    stamp_ns: int        # when it ended (ROS time, sim time under use_sim_time)

    def validate(self) -> ReachEvent:
        """self, or MessageError naming the bad field."""
        if self.reach < 1:
            raise MessageError(f'reach.reach: {self.reach} must be >= 1')
        for key in ('corrections', 'started_ns', 'stamp_ns'):
            if getattr(self, key) < 0:
                raise MessageError(f'reach.{key}: {getattr(self, key)} must be >= 0')
        if self.stamp_ns < self.started_ns:
            raise MessageError(f'reach.stamp_ns: {self.stamp_ns} is before started_ns {self.started_ns}')
        if math.isnan(self.error) or self.error < 0:
            raise MessageError(f'reach.error: {self.error} must be >= 0 (inf: not seen)')
        return self

    def describe(self) -> str:
        """One line for the log (and the status message)."""
        seen = 'hand not seen' if not math.isfinite(self.error) else f'observed error {self.error:.4f}'
        return f'reach {self.reach} done after {self.corrections} correction(s): {seen}'
