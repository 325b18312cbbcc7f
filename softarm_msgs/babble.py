"""The babbling report of the sofm_controller: one record per finished babbling step (pure).

While it babbles, the controller publishes one `BabbleStepEvent` on `names.SOFM_BABBLE_STEP`
(diagnostic_msgs/DiagnosticStatus, `convert.babble_step_to_msg`) when a step is finished:
learned from the view of the arm at rest, or skipped. `stamp_ns` is the stamp of that view
(the capture's frames with the camera trigger, else the settle point; 0 when no view came),
so a listener can pair the step with what it observed of the same frames. `view` carries
the hand's pixels in those frames, every camera that saw it (what a learned step was learned
from): a listener needs no hand_px of its own while babbling. With babbling ahead, the next
command is out before a step finishes: the reports, not the commands, say how many steps
are done.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from softarm_msgs.errors import MessageError
from softarm_msgs.names import _check_name

__all__ = ['BabbleStepEvent', 'format_view']


def format_view(pixels: Mapping[str, Sequence[float]]) -> str:
    """{camera: (u, v)} as `BabbleStepEvent.view`: 'cam:u,v cam:u,v' (repr floats: exact)."""
    return ' '.join(f'{cam}:{float(uv[0])!r},{float(uv[1])!r}' for cam, uv in pixels.items())


@dataclass(frozen=True)
class BabbleStepEvent:
    step: int            # steps finished in this babbling session (the map's file keeps them)
    stamp_ns: int        # stamp of the step's view (0: none came)
    learned: bool        # the map learned from it (False: the hand was not seen, skipped)
    timed_out: bool      # the settle (or the capture) timed out before the view
    view: str = ''       # the hand (u, v) px in the frames of stamp_ns (`format_view`)

    def pixels(self) -> dict[str, tuple[float, float]]:
        """`view` as {camera: (u, v)}, or MessageError naming what is wrong in it."""
        out: dict[str, tuple[float, float]] = {}
        for item in self.view.split():
            cam, _, uv = item.partition(':')
            try:
                _check_name('camera', cam)      # the rule of every camera's topic names
            except ValueError:
                cam = ''
            if not cam or cam in out:
                raise MessageError(f'babble_step.view: {item!r}: camera name missing, not an '
                                   'identifier, or given twice')
            try:
                u, v = (float(x) for x in uv.split(','))
            except ValueError:
                raise MessageError(f'babble_step.view: {item!r} is not cam:u,v') from None
            if not (math.isfinite(u) and math.isfinite(v)):
                raise MessageError(f'babble_step.view: {item!r}: pixels must be finite')
            out[cam] = (u, v)
        return out

    def validate(self) -> BabbleStepEvent:
        """self, or MessageError naming the bad field."""
        if self.step < 1:
            raise MessageError(f'babble_step.step: {self.step} must be >= 1')
        if self.stamp_ns < 0:
            raise MessageError(f'babble_step.stamp_ns: {self.stamp_ns} must be >= 0')
        if self.learned and self.stamp_ns == 0:
            raise MessageError('babble_step.stamp_ns: 0 (no view) but learned is true')
        if not self.pixels() and self.learned:
            raise MessageError('babble_step.view: empty (no camera saw the hand) but learned '
                               'is true')
        return self

    def describe(self) -> str:
        """One line for the status message."""
        return (f'babbling step {self.step} ' + ('learned' if self.learned else 'skipped')
                + (' (settle timed out)' if self.timed_out else ''))
