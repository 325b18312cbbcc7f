"""Small versions of the fuzz benchmark's properties (softarm_control.bench.fuzz_protocol):
whatever comes from the drive and whatever the controller commands, the bridge never raises
anything but CommandRejected and never puts an unsafe pressure on the wire."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from softarm_control.bench.fuzz_protocol import Fuzzer, expected_accept_bound
from softarm_control.drive.bridge import CommandRejected, LinkState, ServoBridge
from softarm_control.params.servo_bridge import ServoBridgeConfig
from softarm_core import drive_protocol as dp
from softarm_core.drive_calibration import load_calibration, resolve_calibration_path

CAL = load_calibration(resolve_calibration_path('drive_calibration.yaml'))
J = CAL.n_joints
CFG = ServoBridgeConfig(max_kpa=300.0)


def wire_pressures(out: bytes) -> list[np.ndarray]:
    return [CAL.units_to_kpa(m.units) for m in
            (dp.decode(f) for f in dp.FrameParser().feed(out)) if isinstance(m, dp.SetPressures)]


def active_bridge() -> ServoBridge:
    b = ServoBridge(CFG, CAL)
    b.connected(0.0)
    b.receive(dp.encode(dp.Encoders(0, np.zeros(J, np.int64)), 0), 0.0)
    assert b.state is LinkState.ACTIVE
    b.take_output()
    return b


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
commands = st.one_of(
    st.lists(st.lists(floats, min_size=2, max_size=2), min_size=J, max_size=J),
    st.lists(st.lists(floats, min_size=0, max_size=4), min_size=0, max_size=2 * J),
    st.lists(st.lists(st.floats(-1.0, 400.0), min_size=2, max_size=2), min_size=J, max_size=J))


@settings(max_examples=200, deadline=None)
@given(cmds=st.lists(commands, min_size=1, max_size=6))
def test_any_command_gives_only_in_limit_pressures_on_the_wire(cmds):
    b = active_bridge()
    for i, cmd in enumerate(cmds):
        try:
            arr = np.array(cmd, dtype=np.float64)
        except ValueError:          # ragged lists: what no message conversion would produce
            continue
        try:
            sent = b.command(arr, 0.01 * (i + 1))
        except CommandRejected:
            sent = False
        out = wire_pressures(b.take_output())
        assert len(out) == int(sent)
        for kpa in out:
            assert kpa.shape == (J, 2) and np.isfinite(kpa).all()
            assert (kpa >= CFG.min_kpa).all() and (kpa <= CFG.max_kpa).all()
            np.testing.assert_allclose(kpa, arr, atol=0.5 / 100.0)   # rounding to drive units


@settings(max_examples=200, deadline=None)
@given(chunks=st.lists(st.binary(max_size=200), max_size=10),
       frames=st.lists(st.tuples(st.sampled_from(list(dp.MsgType)), st.integers(0, 255),
                                 st.binary(max_size=70)), max_size=6))
def test_drive_bytes_never_crash_the_bridge_and_readings_are_finite(chunks, frames):
    b = active_bridge()
    stream = b''.join(c + dp.encode_frame(int(t), s, p) for c, (t, s, p) in zip(chunks, frames))
    now = 0.0
    for i in range(0, len(stream), 37):
        now += 0.005
        for reading in b.receive(stream[i:i + 37], now):
            assert np.isfinite(reading.position).all() and np.isfinite(reading.velocity).all()
        b.tick(now)
        b.take_events()
        b.diagnostic(now)
        # Nothing the drive says makes the bridge command a pressure on its own.
        assert wire_pressures(b.take_output()) == []


def test_fuzzer_cases_hold_the_properties():
    """A few thousand benchmark cases: no crash, no unsafe wire frame, and corrupt frames
    accepted within the CRC-16 bound (the benchmark runs a million)."""
    fuzz = Fuzzer(seed=3, cal=CAL, cfg=CFG)
    for _ in range(3000):
        fuzz.case()
    s = fuzz.stats
    assert s.crashes == 0 and s.wire_violations == 0 and s.nonfinite_readings == 0
    assert not s.violations
    assert s.wire_set_pressures > 100 and s.bridge_commands_rejected > 100
    assert s.corrupt_accepted + s.corrupt_unknown_type <= expected_accept_bound(s.crc_checks)[1]


def test_expected_accept_bound():
    lam, k = expected_accept_bound(65536 * 10)
    assert lam == 10.0 and 18 <= k <= 22   # Poisson(10): 99.9 % quantile is 21
    assert expected_accept_bound(0) == (0.0, 0)
