"""Waiting for a commanded arm to come to rest, one state at a time (pure; no physics).

The simulator's camera trigger and its settle skip (`softarm_sim.sim_runner`) and the
in-process graph that stands in for it (`softarm_control.learning.practice.SimulatedGraph`)
run this one criterion: after the first command since the request, every joint slower than
the arm's settle velocity (and its actuators at their commands) for `hold_ns`, or
`timeout_ns` after that command.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ['NO_COMMAND_NS', 'SettleWait']

#: A request that no command follows gives up after this much simulated time.
NO_COMMAND_NS = 10_000_000_000


@dataclass
class SettleWait:
    """A pending wait: `commanded` marks the command it waits after, `ready` takes one
    sample of the settle criterion per state. `require_motion`: rest counts only once the
    arm has moved since the command (a capture never shows the posture before its command);
    without it, a command that moves the arm less than the settle velocity is at rest after
    `hold_ns` (the practice's small corrections)."""

    requested_ns: int = 0              # when it was requested (simulated time)
    require_motion: bool = True
    commanded_ns: int | None = None    # when the command after the request came
    moved: bool = False
    still_since_ns: int | None = None

    def commanded(self, stamp_ns: int) -> None:
        """A command was applied at `stamp_ns`: the wait runs from the first one."""
        if self.commanded_ns is None:
            self.commanded_ns = stamp_ns

    def ready(self, stamp_ns: int, still: bool, hold_ns: int, timeout_ns: int) -> bool | None:
        """True: at rest; None: timed out; False: not yet. A request that no command follows
        (it crossed the command on the wire, or the consumer stopped) times out too, so a
        pending wait never holds anything for good."""
        if self.commanded_ns is None:     # generous: a consumer may command late, on sim time
            return None if stamp_ns - self.requested_ns >= max(timeout_ns, NO_COMMAND_NS) \
                else False
        if not still:
            self.moved, self.still_since_ns = True, None
        elif self.still_since_ns is None and (self.moved or not self.require_motion):
            self.still_since_ns = stamp_ns
        if self.still_since_ns is not None and stamp_ns - self.still_since_ns >= hold_ns:
            return True
        return None if stamp_ns - self.commanded_ns >= timeout_ns else False
