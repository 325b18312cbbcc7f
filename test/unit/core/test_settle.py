"""SettleWait: the settle criterion the simulator's trigger and settle skip and the in-process
graph share, one state at a time."""

from softarm_core.settle import NO_COMMAND_NS, SettleWait

MS = 1_000_000
HOLD, TIMEOUT = 100 * MS, 3000 * MS


def _run(wait: SettleWait, still_from: int | None, start: int = 0, end: int = 5000) -> int | None:
    """Feed a state every 4 ms from `start`; still from `still_from` (ms) on. Returns the
    stamp (ms) where `ready` was not False, and whether it was True, as (ms, ready)."""
    for t in range(start, end, 4):
        still = still_from is not None and t >= still_from
        ready = wait.ready(t * MS, still, HOLD, TIMEOUT)
        if ready is not False:
            return t, ready
    return None


def test_nothing_counts_before_the_command():
    wait = SettleWait(requested_ns=0)
    assert _run(wait, still_from=0, end=2000) is None      # still, but never commanded
    wait.commanded(2000 * MS)
    assert _run(wait, still_from=2100, start=2000) == (2200, True)


def test_a_capture_needs_motion_a_settle_skip_does_not():
    capture = SettleWait(requested_ns=0)
    capture.commanded(0)
    assert _run(capture, still_from=0) == (3000, None)     # never moved: the timeout
    skip = SettleWait(requested_ns=0, require_motion=False)
    skip.commanded(0)
    assert _run(skip, still_from=0) == (100, True)         # still for the hold


def test_rest_is_the_hold_after_the_last_motion():
    wait = SettleWait(requested_ns=0, require_motion=False)
    wait.commanded(0)
    assert _run(wait, still_from=400) == (500, True)


def test_the_first_command_after_the_request_starts_the_wait():
    wait = SettleWait(requested_ns=0)
    wait.commanded(40 * MS)
    wait.commanded(900 * MS)                               # a later one does not restart it
    assert wait.commanded_ns == 40 * MS


def test_a_request_no_command_follows_gives_up():
    wait = SettleWait(requested_ns=0)
    assert wait.ready(NO_COMMAND_NS - 1, True, HOLD, TIMEOUT) is False
    assert wait.ready(NO_COMMAND_NS, True, HOLD, TIMEOUT) is None
