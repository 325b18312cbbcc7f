"""The bridge's rules with a fake clock: no pressure before encoders, limits, watchdog, link."""

import math

import numpy as np
import pytest

from softarm_control.drive.bridge import CommandRejected, LinkState, ServoBridge
from softarm_control.params.servo_bridge import ServoBridgeConfig
from softarm_core import drive_protocol as dp
from softarm_core.config import ConfigError
from softarm_core.drive_calibration import load_calibration, resolve_calibration_path

CAL = load_calibration(resolve_calibration_path('drive_calibration.yaml'))
J = CAL.n_joints


def sent(bridge):
    """Decoded messages the bridge wants on the wire."""
    return [dp.decode(f) for f in dp.FrameParser().feed(bridge.take_output())]


def of(msgs, cls):
    return [m for m in msgs if type(m) is cls]


def encoders(t_us, rad=None):
    rad = np.zeros(J) if rad is None else rad
    return dp.encode(dp.Encoders(t_us, CAL.rad_to_counts(rad)), 0)


def active_bridge(now=0.0, **cfg):
    b = ServoBridge(ServoBridgeConfig(**cfg), CAL)
    b.connected(now)
    b.receive(encoders(0), now)
    assert b.state is LinkState.ACTIVE
    return b


def test_no_pressure_command_before_encoders_were_read():
    b = ServoBridge(ServoBridgeConfig(), CAL)
    assert not b.command(np.full((J, 2), 50.0), 0.0)  # disconnected: dropped
    b.connected(0.0)
    msgs = sent(b)
    assert of(msgs, dp.ReadEncoders) and of(msgs, dp.Vent)  # sync request, and vent first
    assert not b.command(np.full((J, 2), 50.0), 0.01)
    b.tick(0.02)
    assert not of(sent(b), dp.SetPressures)
    assert b.counters.not_ready == 2
    b.receive(encoders(0), 0.03)
    assert b.command(np.full((J, 2), 50.0), 0.04)
    (cmd,) = of(sent(b), dp.SetPressures)
    np.testing.assert_array_equal(cmd.units, CAL.kpa_to_units(np.full((J, 2), 50.0)))


@pytest.mark.parametrize('bad, match', [
    (np.full((J, 2), 301.0), r'301 kPa outside \[0, 300\]'),
    (np.full((J, 2), -0.5), 'outside'),
    (np.full((J - 1, 2), 10.0), 'shape'),
    (np.full((J, 3), 10.0), 'shape'),
    (np.where(np.eye(J, 2) > 0, np.nan, 10.0), 'NaN or inf'),
    (np.where(np.eye(J, 2) > 0, np.inf, 10.0), 'NaN or inf'),
])
def test_unsafe_commands_never_reach_the_wire(bad, match):
    b = active_bridge()
    sent(b)
    with pytest.raises(CommandRejected, match=match):
        b.command(bad, 0.01)
    assert b.take_output() == b''
    assert b.counters.commands_rejected == 1 and b.counters.commands_sent == 0


def test_limits_are_inclusive_and_the_last_valid_command_stands():
    b = active_bridge(max_kpa=250.0)
    assert b.command(np.full((J, 2), 250.0), 0.01)
    with pytest.raises(CommandRejected):
        b.command(np.full((J, 2), 250.01), 0.02)
    assert [m.units.max() for m in of(sent(b), dp.SetPressures)] == [25000]


def test_watchdog_vents_once_after_the_timeout_and_rearms_on_the_next_command():
    b = active_bridge(watchdog_timeout_s=0.2, safe_vent_kpa=20.0)
    b.command(np.full((J, 2), 80.0), 1.0)
    sent(b)
    for t in np.arange(1.0, 1.2 - 1e-9, 0.004):
        b.receive(encoders(int(t * 1e6)), t)
        b.tick(t)
    assert not of(sent(b), dp.Vent)
    b.receive(encoders(1_201_000), 1.201)
    b.tick(1.201)
    (vent,) = of(sent(b), dp.Vent)
    assert vent.level == CAL.vent_units(20.0) == 2000
    b.tick(1.3)
    assert not of(sent(b), dp.Vent), 'the watchdog vents once per expiry'
    # A rejected command does not feed the watchdog; a valid one re-arms it.
    with pytest.raises(CommandRejected):
        b.command(np.full((J, 2), 1e6), 1.31)
    b.command(np.full((J, 2), 80.0), 1.32)
    b.receive(encoders(1_500_000), 1.5)
    b.tick(1.5)
    assert b.counters.watchdog_trips == 1
    b.receive(encoders(1_530_000), 1.53)
    b.tick(1.53)
    assert of(sent(b), dp.Vent) and b.counters.watchdog_trips == 2


def test_stall_holds_commands_until_encoders_return():
    b = active_bridge(link_timeout_s=0.25)
    b.command(np.full((J, 2), 10.0), 0.1)
    b.tick(0.2)
    assert b.state is LinkState.ACTIVE
    b.tick(0.26)
    assert b.state is LinkState.SYNCING and b.counters.stalls == 1
    sent(b)
    assert not b.command(np.full((J, 2), 10.0), 0.4)
    assert not of(sent(b), dp.SetPressures)
    b.receive(encoders(500_000), 0.5)
    assert b.state is LinkState.ACTIVE
    assert b.command(np.full((J, 2), 10.0), 0.5)
    # SYNCING for longer than reopen_after_s asks the caller to reopen the port.
    b.tick(1.0)
    assert b.state is LinkState.SYNCING and b.counters.stalls == 2
    b.tick(2.9)
    assert not b.wants_reopen
    b.tick(3.01)
    assert b.wants_reopen


def test_disconnect_backs_off_and_resets_after_encoders():
    b = active_bridge(reconnect_min_s=0.1, reconnect_max_s=0.5)
    b.command(np.full((J, 2), 10.0), 0.0)
    b.disconnected(1.0, 'read: device reports readiness to read but returned no data')
    assert b.take_output() == b'', 'nothing queued for a dead port survives the reconnect'
    assert not b.command(np.full((J, 2), 10.0), 1.0)
    assert b.take_output() == b''
    times = []
    now = 1.0
    for _ in range(5):
        while not b.reconnect_due(now):
            now = round(now + 0.01, 2)
        times.append(now)
        b.open_failed(now, 'no such file')
    assert np.allclose(np.diff(times), [0.2, 0.4, 0.5, 0.5], atol=0.011)  # 10 ms polling
    events = b.take_events()
    assert any('link lost' in e.text and e.level == 'error' for e in events)
    while not b.reconnect_due(now):
        now = round(now + 0.01, 2)
    b.connected(now)
    assert of(sent(b), dp.Vent), 'after a drop the drive is vented before anything else'
    b.receive(encoders(0), now)
    b.disconnected(now + 1, 'again')
    assert b.reconnect_due(now + 1 + 0.1)


def test_shutdown_vents_to_the_safe_pressure():
    b = active_bridge(safe_vent_kpa=5.0)
    sent(b)
    (vent,) = of([dp.decode(f) for f in dp.FrameParser().feed(b.shutdown(3.0))], dp.Vent)
    assert vent.level == 500


def test_readings_velocity_and_bad_frames():
    b = active_bridge()
    rad = np.linspace(-0.5, 0.5, J)
    (r,) = b.receive(encoders(10_000, rad), 0.01)
    np.testing.assert_allclose(r.position, rad, atol=2 * math.pi / 4096)
    np.testing.assert_allclose(r.velocity, rad / 0.01, rtol=1e-3, atol=0.1)
    # A frame with the wrong joint count and a corrupted one are counted, never published.
    wrong_j = dp.encode(dp.Encoders(20_000, np.zeros(J + 1, dtype=int)), 1)
    corrupt = bytearray(encoders(30_000, rad + 1.0))
    corrupt[8] ^= 0x40
    assert b.receive(wrong_j + bytes(corrupt), 0.03) == []
    assert b.counters.bad_payload == 1 and b.parser.stats.crc_errors >= 1
    d = b.diagnostic(0.03)
    assert d.level == 0 and d.values['bad_payload'] == '1'
    assert int(d.values['parser_crc_errors']) >= 1


def test_nack_and_faults_are_reported():
    b = active_bridge()
    b.receive(dp.encode(dp.Nack(1, 5, dp.NACK_OUT_OF_RANGE), 0)
              + dp.encode(dp.Status(dp.FAULT_SUPPLY_LOW, 10, 0), 1), 0.1)
    texts = [e.text for e in b.take_events()]
    assert any('refused SET_PRESSURES' in t for t in texts)
    assert any('supply_low' in t for t in texts)
    assert b.diagnostic(0.1).level == 1


@pytest.mark.parametrize('cfg, match', [
    (dict(min_kpa=10.0, max_kpa=5.0), 'must be < max_kpa'),
    (dict(safe_vent_kpa=400.0), 'safe_vent_kpa'),
    (dict(watchdog_timeout_s=0.0), 'watchdog_timeout_s'),
    (dict(max_kpa=700.0), 'calibration can express'),
])
def test_bad_config(cfg, match):
    with pytest.raises(ConfigError, match=match):
        ServoBridge(ServoBridgeConfig(**cfg), CAL)


def test_safe_vent_must_mean_one_pressure_on_every_joint():
    from softarm_core.drive_calibration import parse_calibration
    joint = dict(counts_per_rev=4096, zero_count=0, direction=1, offset_units=0)
    cal = parse_calibration({'version': 1, 'joints': [
        {**joint, 'name': 'a', 'units_per_kpa': 100.0},
        {**joint, 'name': 'b', 'units_per_kpa': 50.0}]})
    with pytest.raises(ConfigError, match='different drive level per joint'):
        ServoBridge(ServoBridgeConfig(safe_vent_kpa=10.0), cal)
    ServoBridge(ServoBridgeConfig(safe_vent_kpa=0.0), cal)


def test_velocity_of_noisy_12_bit_encoders_can_tell_a_settled_arm():
    """1 mrad noise + 2 pi / 4096 quantization at 100 Hz: finite differences would be
    ~0.1 rad/s of noise; the windowed slope must stay below the 0.02 rad/s settle threshold
    and still follow a real motion."""
    rng = np.random.default_rng(0)
    b = active_bridge()
    speeds = []
    for k in range(1, 201):               # 1 s still, then 1 s at 0.5 rad/s on every joint
        t = k * 0.01
        true = np.full(J, 0.3 + (0.5 * (t - 1.0) if t > 1.0 else 0.0))
        (r,) = b.receive(encoders(int(t * 1e6), true + rng.normal(0, 1e-3, J)), t)
        speeds.append(r.velocity)
    speeds = np.array(speeds)
    assert np.abs(speeds[25:100]).max() < 0.02
    np.testing.assert_allclose(speeds[130:], 0.5, atol=0.03)


def pressures_sent(bridge):
    return [CAL.units_to_kpa(m.units) for m in of(sent(bridge), dp.SetPressures)]


def test_first_movement_after_a_vent_is_slewed_then_commands_pass():
    b = active_bridge(first_move_kpa_s=100.0)
    sent(b)
    goal = np.full((J, 2), 150.0)
    assert b.command(goal, 0.0)
    seen = [(0.0, p) for p in pressures_sent(b)]
    t = 0.0
    while t < 2.0:                      # the controller holds its command at 20 Hz
        t += 0.01
        b.receive(encoders(int(t * 1e6)), t)
        b.tick(t)
        if round(t * 100) % 5 == 0:
            b.command(goal, t)
        seen += [(t, p) for p in pressures_sent(b)]
    units = CAL.units_to_kpa(np.ones((J, 2))).max() - CAL.units_to_kpa(np.zeros((J, 2))).max()
    for when, p in seen:                # never faster than the limit from the vent level
        assert p.max() <= 100.0 * when + units, (when, p.max())
    seen = [p for _, p in seen]
    np.testing.assert_allclose(seen[-1], goal, atol=units)  # reached after 1.5 s
    assert 140 <= len(seen)                                 # in steps, not one jump
    assert b.command(np.full((J, 2), 10.0), t + 0.01)       # reached: the next goes out whole
    np.testing.assert_allclose(pressures_sent(b)[-1], 10.0, atol=units)


def test_watchdog_vent_rearms_the_slow_first_movement():
    b = active_bridge(first_move_kpa_s=100.0, watchdog_timeout_s=0.2)
    b.command(np.full((J, 2), 50.0), 0.0)
    for i in range(1, 80):              # reach the goal (0.5 s at 100 kPa/s)
        t = i * 0.01
        b.receive(encoders(int(t * 1e6)), t)
        b.command(np.full((J, 2), 50.0), t)
        b.tick(t)
    sent(b)
    b.receive(encoders(int(1.0 * 1e6)), 1.0)
    b.tick(1.0)                         # 0.21 s without a command: vent
    assert of(sent(b), dp.Vent)
    b.command(np.full((J, 2), 50.0), 1.0)
    (p,) = pressures_sent(b)
    assert p.max() < 5.0                # from the vent level again, not a jump to 50 kPa


def test_emergency_stop_vents_at_once_and_refuses_until_reset():
    b = active_bridge()
    b.command(np.full((J, 2), 80.0), 0.0)
    sent(b)
    b.emergency_stop(0.01, 'test')
    assert of(sent(b), dp.Vent) and b.estopped
    with pytest.raises(CommandRejected, match='emergency stop engaged'):
        b.command(np.full((J, 2), 80.0), 0.02)
    assert b.diagnostic(0.02).level == 2 and 'EMERGENCY STOP' in b.diagnostic(0.02).message
    assert b.reset_emergency_stop(0.03) and not b.reset_emergency_stop(0.04)
    assert b.command(np.full((J, 2), 80.0), 0.05)


def test_dry_run_sends_no_pressures_but_says_what_it_would():
    b = active_bridge(dry_run=True, dry_run_print_s=0.1)
    b.take_events()
    for i in range(10):
        assert b.command(np.full((J, 2), 42.0), i * 0.02)
    msgs = sent(b)
    assert not of(msgs, dp.SetPressures)
    lines = [e.text for e in b.take_events() if e.text.startswith('dry-run')]
    assert len(lines) == 2 and '42.0/42.0' in lines[0]      # at t = 0 and t = 0.1 (5 commands)
    assert '(5 command(s))' in lines[1]
    b.receive(encoders(1_000_000), 1.0)
    b.tick(1.0)                          # the watchdog still vents for real
    assert of(sent(b), dp.Vent)


def test_shutdown_vents_and_refuses_later_commands():
    b = active_bridge()
    out = [dp.decode(f) for f in dp.FrameParser().feed(b.shutdown(0.0))]
    assert of(out, dp.Vent)
    with pytest.raises(CommandRejected, match='shut down'):
        b.command(np.full((J, 2), 10.0), 0.01)
