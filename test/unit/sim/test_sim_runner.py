"""SimRunner: stamps, frame hand-off and resets, in-process (no ROS)."""

import threading
import time

import numpy as np
import pytest

from softarm_sim.arms import make_arm
from softarm_sim.sim_runner import SimRunner


def _run(runner, until, timeout=20.0):
    runner.start()
    deadline = time.monotonic() + timeout
    try:
        while not until() and time.monotonic() < deadline:
            assert runner.error is None, runner.error
            time.sleep(0.01)
    finally:
        runner.stop()
    assert runner.error is None, runner.error
    assert until(), 'timed out'


def _wait(until, deadline: float) -> None:
    """Until `until()` holds or the monotonic `deadline` passes (the asserts after it say
    which)."""
    while not until() and time.monotonic() < deadline:
        time.sleep(0.01)


def _recorded_planar(**kw):
    """A planar runner in lock-step (10 Hz cameras) that records its states and its frames'
    stamps (frames appended under `lock`)."""
    states, frames, lock = [], [], threading.Lock()

    def on_frames(stamp, images):
        with lock:
            frames.append(stamp)

    arm = make_arm('planar')
    runner = SimRunner(arm, speed_factor=0.0, state_rate_hz=250.0, camera_rate_hz=10.0,
                       on_state=states.append, on_frames=on_frames, **kw)
    return arm, runner, states, frames, lock


def test_states_are_evenly_stamped_and_frames_carry_the_state_stamp():
    states, frames = [], []
    lock = threading.Lock()

    def on_frames(stamp, images):
        with lock:
            frames.append((stamp, {k: v.shape for k, v in images.items()}))

    arm = make_arm('planar')
    runner = SimRunner(arm, speed_factor=0.0, state_rate_hz=250.0, camera_rate_hz=20.0,
                       on_state=states.append, on_frames=on_frames)
    _run(runner, lambda: len(frames) >= 5)
    stamps = np.array([s.stamp_ns for s in states])
    # 2 steps of 2 ms; lock-step, states are thinned to at most 250 per wall second
    assert np.all(np.diff(stamps) > 0) and np.all(stamps % 4_000_000 == 0)
    state_stamps = set(stamps.tolist())
    for stamp, shapes in frames:
        assert stamp in state_stamps                    # a frame shows a published state
        assert shapes == {'overhead': (480, 640, 3)}
    frame_stamps = np.array([f[0] for f in frames])
    # lock-step: every frame due at 20 Hz of simulated time is made, none dropped
    # (50 ms apart, each on the first 4 ms state at or after its due time)
    assert np.all(np.abs(np.diff(frame_stamps) - 50_000_000) <= 4_000_000)
    assert runner.stats.frames_dropped == 0
    assert set(states[-1].markers) == {'hand', 'wrist', 'target'}


def test_a_capture_shows_the_arm_at_rest_after_the_movement_and_nothing_else():
    arm, runner, states, frames, lock = _recorded_planar(trigger_hold_s=60.0)
    runner.start()
    try:
        deadline = time.monotonic() + 20
        _wait(lambda: len(frames) >= 2, deadline)   # periodic frames first
        assert runner.request_capture()
        requested = runner.stamp_ns
        time.sleep(0.3)            # no command yet: the capture waits for one
        assert runner.stats.captures == 0
        runner.command(lambda a: a.apply_motor(np.array([0.9, 0.2, 0.7])))
        _wait(lambda: runner.stats.captures >= 1, deadline)
        time.sleep(0.3)            # trigger mode: no periodic frame follows the capture
    finally:
        runner.stop()
    assert runner.error is None, runner.error
    assert runner.stats.captures == 1 and runner.stats.capture_timeouts == 0
    with lock:
        captured = frames[-1]
        assert len(frames) == runner.stats.frames
    by_stamp = {s.stamp_ns: s for s in states}
    rest = by_stamp[captured]                  # the captured state was published
    assert np.all(np.abs(rest.velocity) < arm.config.settle_velocity)
    assert rest.position[0] > 0.5              # where the command took it, not home
    # trigger mode: no periodic frame from the request to the capture, nor after it
    assert frames[-2] <= requested < captured


def test_a_capture_is_announced_after_its_state_and_before_its_frames_and_a_command_may_follow():
    """on_capture(stamp) comes after that state was handed on and before its frames; a
    request and a command sent from on_capture (babbling ahead) are the next capture's."""
    events, lock = [], threading.Lock()
    arm = make_arm('planar')
    runner = None

    def on_capture(stamp):
        with lock:
            events.append(('capture', stamp))
            again = sum(e[0] == 'capture' for e in events) < 3
        if again:                       # the next step, while these frames render
            runner.request_capture()
            runner.command(lambda a: a.apply_motor(np.array([0.9, 0.2, 0.7]) if len(events) % 2
                                                   else np.array([0.2, 0.8, 0.3])))

    def on_state(state):
        with lock:
            events.append(('state', state.stamp_ns))

    def on_frames(stamp, images):
        with lock:
            events.append(('frames', stamp))

    runner = SimRunner(arm, speed_factor=0.0, on_state=on_state, on_frames=on_frames,
                       on_capture=on_capture, trigger_hold_s=60.0)
    runner.start()
    try:
        deadline = time.monotonic() + 30
        assert runner.request_capture()
        requested = runner.stamp_ns
        runner.command(lambda a: a.apply_motor(np.array([0.2, 0.8, 0.3])))
        _wait(lambda: runner.stats.captures >= 3, deadline)
        time.sleep(0.3)
    finally:
        runner.stop()
    assert runner.error is None, runner.error
    with lock:
        captures = [stamp for kind, stamp in events if kind == 'capture']
        assert len(captures) == 3 == runner.stats.captures
        for stamp in captures:
            i = events.index(('capture', stamp))
            assert ('state', stamp) in events[:i]          # its state went out first
            assert ('frames', stamp) in events[i + 1:]     # its frames after
        frames = [stamp for kind, stamp in events if kind == 'frames']
    # trigger mode: every frame after the first request is a capture
    assert [f for f in frames if f > requested] == captures
    assert captures == sorted(set(captures))


def test_babbling_on_the_trigger_clock_comes_at_most_at_the_trigger_state_rate():
    """Lock-step in trigger mode, a capture's state goes out (its consumers pair it by its
    stamp) but carries /clock only when one is due: at most trigger_state_rate_hz per wall
    second, so the nodes' /clock does not scale with the babbling rate. Without a trigger,
    every state carries it."""
    seen, lock = [], threading.Lock()       # (stamp, clock) per state
    captures: list[int] = []
    first_capture_wall: list[float] = []
    arm = make_arm('planar')
    runner = None
    postures = [np.array([0.9, 0.2, 0.7]), np.array([0.2, 0.8, 0.3])]

    def on_state(state):
        with lock:
            seen.append((state.stamp_ns, state.clock))

    def on_capture(stamp):
        with lock:
            if not captures:     # the states after this one are decided after this instant
                first_capture_wall.append(time.monotonic())
            captures.append(stamp)
            again = len(captures) < 12
        if again:                               # babbling ahead: the next step at once
            runner.request_capture()
            runner.command(lambda a: a.apply_motor(postures[len(captures) % 2]))

    rate = 10.0
    runner = SimRunner(arm, speed_factor=0.0, on_state=on_state, on_capture=on_capture,
                       trigger_state_rate_hz=rate, trigger_hold_s=60.0)
    runner.start()
    try:
        assert runner.request_capture()
        runner.command(lambda a: a.apply_motor(postures[0]))
        _wait(lambda: runner.stats.captures >= 12, time.monotonic() + 30)
    finally:
        runner.stop()
        stopped_wall = time.monotonic()
    assert runner.error is None, runner.error
    with lock:
        assert len(captures) == 12
        stamps = dict(seen)
        assert set(captures) <= set(stamps)                   # every capture's state went out
        # only captures' states go without /clock; those that carry it are decided a period
        # apart, all between the first capture and the stop: at most window / period + 1 of
        # them, however late each was handed on (a bound a loaded machine cannot break)
        assert all(clock or stamp in captures for stamp, clock in stamps.items())
        clocked = sum(1 for stamp, clock in seen if clock and stamp > captures[0])
        window = stopped_wall - first_capture_wall[0]
        assert clocked <= window * rate + 1, (clocked, window)

    states = []
    runner = SimRunner(make_arm('planar'), speed_factor=0.0, on_state=states.append)
    _run(runner, lambda: len(states) >= 50)
    assert all(state.clock for state in states)


def test_a_command_that_does_not_move_the_arm_is_captured_at_the_settle_timeout():
    frames = []
    arm = make_arm('planar')
    runner = SimRunner(arm, speed_factor=0.0, on_frames=lambda stamp, images: frames.append(stamp))
    motor = np.array([0.6, 0.4, 0.5])
    runner.start()
    try:
        deadline = time.monotonic() + 20
        for n in (1, 2):           # the second time the arm is there already
            runner.request_capture()
            runner.command(lambda a: a.apply_motor(motor))
            _wait(lambda: runner.stats.captures >= n, deadline)
    finally:
        runner.stop()
    assert runner.error is None, runner.error
    assert runner.stats.captures == 2 and runner.stats.capture_timeouts == 1


def test_a_request_no_command_follows_times_out_and_periodic_frames_come_back(monkeypatch):
    """A trigger that crossed its command on the wire (or whose consumer stopped) must not
    hold the cameras for good: the capture times out, then the periodic frames return. The
    timeouts shortened (10 s with no command, 3 s settle: each sat out at real time)."""
    import dataclasses

    import softarm_core.settle
    from softarm_sim.arms import load_arm_config
    monkeypatch.setattr(softarm_core.settle, 'NO_COMMAND_NS', 500_000_000)
    frames = []
    arm = make_arm('planar', dataclasses.replace(load_arm_config('planar'),
                                                 settle_timeout_s=0.5))
    runner = SimRunner(arm, speed_factor=0.0, trigger_hold_s=0.2,
                       on_frames=lambda stamp, images: frames.append(stamp))
    runner.start()
    try:
        runner.request_capture()                      # and no command after it
        deadline = time.monotonic() + 30
        _wait(lambda: runner.stats.captures >= 1, deadline)
        seen = len(frames)
        _wait(lambda: len(frames) >= seen + 3, deadline)
    finally:
        runner.stop()
    assert runner.error is None, runner.error
    assert runner.stats.captures == 1 and runner.stats.capture_timeouts == 1
    assert len(frames) >= seen + 3, 'no periodic frames after the timed-out capture'


def test_an_arm_at_rest_with_no_new_command_runs_in_real_time_until_the_next_command():
    """Lock-step, an idle arm (still, no new command) shows the same picture frame after
    frame: real time then, not a busy core. A hold (the same command again) keeps it idle;
    a new command runs it flat out again, until it is idle at its new rest."""
    arm, runner, states, frames, lock = _recorded_planar(idle_after_s=0.5)
    runner.start()
    try:
        deadline = time.monotonic() + 30
        _wait(lambda: runner.idle, deadline)
        assert runner.idle and runner.stats.idle_periods == 1
        _wait(lambda: runner.pace == 1.0, deadline)              # paced at real time
        assert runner.pace == 1.0
        runner.command(lambda a: None, changed=False)          # a hold
        time.sleep(0.3)
        assert runner.idle and runner.pace == 1.0 and runner.stats.idle_periods == 1
        runner.command(lambda a: a.apply_motor(np.full(a.n_motors, 0.8)))
        assert not runner.idle
        _wait(lambda: runner.stats.idle_periods == 2, deadline)
    finally:
        runner.stop()
    assert runner.error is None, runner.error
    assert runner.stats.idle_periods == 2 and runner.idle


def test_idle_states_come_at_the_idle_rate_of_simulated_time_not_the_state_rate():
    """Idle, the same state again: states (so /clock) at idle_state_rate_hz of simulated
    time, with the frames, not at the 250 Hz state rate; a new command ends it."""
    seen: list[tuple[int, bool]] = []
    arm = make_arm('planar')
    runner = SimRunner(arm, speed_factor=0.0, state_rate_hz=250.0, camera_rate_hz=10.0,
                       idle_after_s=0.5, idle_state_rate_hz=5.0,
                       on_state=lambda s: seen.append((s.stamp_ns, runner.idle)))
    runner.start()
    try:
        deadline = time.monotonic() + 30
        _wait(lambda: sum(idle for _, idle in seen) >= 8, deadline)
        runner.command(lambda a: a.apply_motor(np.full(a.n_motors, 0.8)))
        _wait(lambda: not seen[-1][1] and len(seen) > 5, deadline)
    finally:
        runner.stop()
    assert runner.error is None, runner.error
    idle = np.array([s for s, i in seen if i])
    # each idle state a frame's (10 Hz) or the idle rate's; never the state rate's 4 ms
    gaps = np.diff(idle)
    assert len(idle) >= 8 and np.all(gaps >= 100_000_000 - 4_000_000), gaps
    busy = np.array([s for s, i in seen if not i])
    assert np.min(np.diff(busy)) == 4_000_000       # flat out before: every state period
    with pytest.raises(ValueError, match='idle_state_rate_hz'):
        SimRunner(make_arm('planar'), speed_factor=0.0, idle_state_rate_hz=0.0)


def test_a_settle_skip_renders_nothing_until_the_arm_rests_then_frames_at_the_rate():
    """The practice's rests: no frame of the settling arm; the first frame after the command
    shows the arm at rest, where the command took it; the camera rate then resumes."""
    arm, runner, states, frames, lock = _recorded_planar()
    runner.start()
    try:
        deadline = time.monotonic() + 20
        _wait(lambda: len(frames) >= 2, deadline)   # periodic frames first
        assert runner.skip_settle()
        runner.command(lambda a: a.apply_motor(np.array([0.9, 0.2, 0.7])))
        commanded = runner.stamp_ns
        with lock:
            before = len(frames)
        _wait(lambda: len(frames) >= before + 4, deadline)
    finally:
        runner.stop()
    assert runner.error is None, runner.error
    assert runner.stats.settle_skips == 1 and runner.stats.settle_timeouts == 0
    assert runner.stats.captures == 0
    with lock:
        after = [f for f in frames if f > commanded]
    by_stamp = {s.stamp_ns: s for s in states}
    first = by_stamp[after[0]]                 # its state was published
    assert np.all(np.abs(first.velocity) < arm.config.settle_velocity)
    # and so was the state where that rest began, the hold before it: a consumer's own rest
    # detection sees the whole hold, however few states went out while the physics ran
    began = by_stamp[after[0] - int(arm.config.settle_hold_s * 1e9)]
    assert np.all(np.abs(began.velocity) < arm.config.settle_velocity)
    stamps = [s.stamp_ns for s in states]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    assert first.position[0] > 0.5             # where the command took it, not home
    # the settle took longer than a frame period: frames would have come during it
    assert after[0] - commanded > 2 * runner.camera_period_ns
    # then the camera rate again, from the frame at rest
    gaps = np.diff(after[:4])
    assert np.all(np.abs(gaps - runner.camera_period_ns) <= 4_000_000), gaps


def test_a_settle_skip_after_a_command_that_does_not_move_the_arm_ends_at_the_hold():
    """A practice correction may move the arm less than the settle velocity: the skip
    ends after the settle hold, not at the settle timeout (no motion is required)."""
    frames = []
    arm = make_arm('planar')
    runner = SimRunner(arm, speed_factor=0.0, camera_rate_hz=10.0,
                       on_frames=lambda stamp, images: frames.append(stamp))
    motor = np.array([0.6, 0.4, 0.5])
    runner.start()
    try:
        deadline = time.monotonic() + 20
        runner.skip_settle()
        runner.command(lambda a: a.apply_motor(motor))
        there = runner.stamp_ns
        _wait(lambda: any(f > there for f in frames), deadline)   # the frame at rest there
        runner.skip_settle()
        runner.command(lambda a: a.apply_motor(motor))   # the arm is there already
        commanded = runner.stamp_ns
        _wait(lambda: any(f > commanded for f in frames), deadline)
    finally:
        runner.stop()
    assert runner.error is None, runner.error
    assert runner.stats.settle_skips == 2 and runner.stats.settle_timeouts == 0
    first = min(f for f in frames if f > commanded)
    hold_ns = int(arm.config.settle_hold_s * 1e9)
    assert first - commanded < hold_ns + runner.camera_period_ns, (first - commanded)


def test_at_a_hardware_like_pace_a_settle_skip_is_ignored_and_frames_free_run():
    frames = []
    runner = SimRunner(make_arm('planar'), speed_factor=2.0, camera_rate_hz=10.0,
                       on_frames=lambda stamp, images: frames.append(stamp))
    assert not runner.skip_settle()
    runner.command(lambda a: a.apply_motor(np.array([0.9, 0.2, 0.7])))
    commanded = runner.stamp_ns
    _run(runner, lambda: len([f for f in frames if f > commanded]) >= 3)
    assert runner.stats.settle_skips == 0
    first = min(f for f in frames if f > commanded)
    assert first - commanded <= 2 * runner.camera_period_ns   # the settle was not skipped


def test_commands_move_the_arm_and_reset_keeps_time_monotonic():
    states = []
    arm = make_arm('planar')
    runner = SimRunner(arm, speed_factor=0.0, publish_cameras=False, on_state=states.append)
    runner.with_arm(lambda a: a.apply_motor(np.array([1.0, 0.0, 1.0])))
    # (the arm at rest soon idles: states then come at 10 Hz, so wait for the posture)
    _run(runner, lambda: len(states) > 10 and states[-1].position[0] > 1.4)
    assert states[-1].position[0] > 1.4                 # shoulder went to its upper limit
    before = runner.stamp_ns
    runner.reset()
    assert runner.stamp_ns == before
    n = len(states)
    _run(runner, lambda: len(states) > n + 2 and abs(states[-1].position[0]) < 0.2)
    stamps = np.array([s.stamp_ns for s in states])
    assert np.all(np.diff(stamps) > 0)
    assert abs(states[-1].position[0]) < 0.2             # back home, servo goal reset


def test_speed_factor_paces_simulated_time():
    states = []
    runner = SimRunner(make_arm('planar'), speed_factor=2.0, publish_cameras=False,
                       on_state=states.append)
    t0 = time.monotonic()
    _run(runner, lambda: len(states) >= 125)            # 0.5 s of simulated time
    wall = time.monotonic() - t0
    assert wall > 0.2                                   # not run flat out (would be ~ms)
    assert runner.stats.sim_time_s / runner.stats.wall_time_s < 2.5


def test_bad_runner_parameters():
    with pytest.raises(ValueError, match='speed_factor'):
        SimRunner(make_arm('planar'), speed_factor=-1.0)
    with pytest.raises(ValueError, match='idle_after_s'):
        SimRunner(make_arm('planar'), speed_factor=0.0, idle_after_s=0.0)
