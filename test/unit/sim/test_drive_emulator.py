"""The emulated drive in-process, over a real pty, backed by a tiny fake arm (fast)."""

import os
import time

import numpy as np
import pytest

from softarm_core import drive_protocol as dp
from softarm_core.drive_calibration import load_calibration, resolve_calibration_path
from softarm_sim.drive_emulator import DriveEmulator, EmulatorConfig

CAL = load_calibration(resolve_calibration_path('drive_calibration.yaml'))


class FakeArm:
    """First-order joints: angle -> 1e-3 rad/kPa * (agonist - antagonist), 1 ms steps."""

    joint_names = ('wrist_roll', 'shoulder_yaw', 'shoulder_pitch', 'elbow', 'wrist_pitch')
    timestep_ns = 1_000_000

    def __init__(self):
        self.steps = 0
        self.theta = np.zeros(5)
        self.command = np.zeros((5, 2))
        self.applied = []

    @property
    def time_ns(self):
        return self.steps * self.timestep_ns

    def step(self, n=1):
        for _ in range(n):
            goal = 1e-3 * (self.command[:, 0] - self.command[:, 1])
            self.theta += (goal - self.theta) * 0.02
        self.steps += n

    def apply_pressures(self, kpa):
        kpa = np.asarray(kpa, dtype=float)
        if kpa.shape != (5, 2) or (kpa < 0).any() or (kpa > 500).any():
            raise ValueError(f'pressures outside [0, 500]: {kpa}')
        self.command = kpa
        self.applied.append(kpa.copy())

    def joint_angles(self):
        return self.theta.copy()


class Host:
    """The test's end of the line: the pty slave, raw, non-blocking."""

    def __init__(self, path):
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        self.parser = dp.FrameParser()
        self.seq = dp.Sequencer()

    def send(self, msg):
        os.write(self.fd, self.seq.encode(msg))

    def read(self, emu, seconds, until=None):
        """What arrives in `seconds` of wall time; with `until`, until until() holds (at most
        10 s: a loaded machine delivers fewer frames per wall second, never none)."""
        msgs, end = [], time.monotonic() + (seconds if until is None else 10.0)
        while time.monotonic() < end and not (until is not None and until()):
            emu.poll(0.002)
            try:
                msgs += [dp.decode(f) for f in self.parser.feed(os.read(self.fd, 4096))]
            except BlockingIOError:
                pass
        return msgs

    def close(self):
        os.close(self.fd)


@pytest.fixture
def rig(tmp_path):
    arm = FakeArm()
    emu = DriveEmulator(arm, CAL, tmp_path / 'drive', EmulatorConfig(host_timeout_s=0.5),
                        record=tmp_path / 'rec.jsonl')
    emu.open()
    host = Host(tmp_path / 'drive')
    yield arm, emu, host
    host.close()
    emu.shutdown()


def of(msgs, cls):
    return [m for m in msgs if type(m) is cls]


def test_commands_are_applied_in_arm_order_and_acked(rig):
    arm, emu, host = rig
    kpa = np.array([[100.0, 0.0], [0.0, 50.0], [10.0, 10.0], [0.0, 0.0], [300.0, 200.0]])
    host.send(dp.SetPressures(CAL.kpa_to_units(kpa)))
    msgs = host.read(emu, 0.3)
    assert of(msgs, dp.Ack)[0].acked_type == dp.MsgType.SET_PRESSURES
    # calibration order shoulder_yaw..wrist_roll; the fake arm lists wrist_roll first
    np.testing.assert_allclose(arm.applied[0], kpa[[4, 0, 1, 2, 3]])
    enc = of(msgs, dp.Encoders)
    assert len(enc) >= 5, f'{len(enc)} encoder frames in 0.3 s at 100 Hz'  # loose: loaded CI
    assert np.all(np.diff([e.time_us for e in enc]) > 0)
    np.testing.assert_allclose(CAL.counts_to_rad(enc[-1].counts)[0], 0.1, atol=0.01)
    assert enc[-1].time_us == pytest.approx(arm.time_ns / 1000, abs=20_000)
    assert [r.kind for r in emu.received] == ['set_pressures']
    assert (emu.link.parent / 'rec.jsonl').read_text().count('set_pressures') == 1


def test_refusals_status_heartbeat_and_host_timeout(rig):
    arm, emu, host = rig
    host.send(dp.SetPressures(CAL.kpa_to_units(np.full((5, 2), 600.0))))  # beyond the arm
    host.send(dp.SetPressures(np.zeros((3, 2), dtype=int)))               # wrong J
    host.send(dp.Heartbeat(77))
    os.write(host.fd, b'\xa5\x02\x03\x00zz\x00\x00')                       # bad CRC
    host.send(dp.ReadStatus())
    msgs = host.read(emu, 0.1)
    assert [n.reason for n in of(msgs, dp.Nack)] == [dp.NACK_OUT_OF_RANGE, dp.NACK_BAD_PAYLOAD]
    assert of(msgs, dp.HeartbeatReply) == [dp.HeartbeatReply(77)]
    (status,) = of(msgs, dp.Status)
    assert status.faults & dp.FAULT_BAD_FRAME and status.frames_rejected == 2
    assert arm.applied == []
    # Host silent for host_timeout_s: the drive vents on its own and says so.
    host.read(emu, 0.6)
    host.send(dp.ReadStatus())
    (status,) = of(host.read(emu, 0.05), dp.Status)
    assert status.faults & dp.FAULT_VENTED
    np.testing.assert_array_equal(arm.applied[-1], np.zeros((5, 2)))
    assert emu.stats.host_timeouts == 1


def test_corrupt_and_drop_faults(rig):
    arm, emu, host = rig
    emu.set_faults(corrupt_rate=1.0)
    msgs = host.read(emu, 0.2, until=lambda: emu.stats.frames_corrupted > 11)
    assert not of(msgs, dp.Encoders)
    assert host.parser.stats.crc_errors >= emu.stats.frames_corrupted - 1 > 10
    emu.set_faults(corrupt_rate=0.0, drop_rate=0.05)
    frames = host.parser.stats.frames
    host.read(emu, 0.3, until=lambda: emu.stats.bytes_dropped > 0
              and host.parser.stats.frames > frames)
    assert emu.stats.bytes_dropped > 0 and host.parser.stats.frames > frames
    with pytest.raises(ValueError, match='drop_rate'):
        emu.set_faults(drop_rate=2.0)


def test_stall_and_hang_up(rig):
    arm, emu, host = rig
    emu.stall(0.2)
    assert not of(host.read(emu, 0.15), dp.Encoders)
    assert of(host.read(emu, 0.15), dp.Encoders)
    emu.hang_up(0.2)
    emu.poll()
    assert not emu.link.exists()
    with pytest.raises(OSError):        # the host's line is dead
        for _ in range(3):
            if os.read(host.fd, 4096) == b'':
                raise OSError('hung up')
    host.close()
    end = time.monotonic() + 0.5
    while not emu.link.exists() and time.monotonic() < end:
        emu.poll(0.01)
    assert emu.link.is_symlink() and emu.pty_generation == 2
    host.fd = os.open(emu.link, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
    assert of(host.read(emu, 0.1), dp.Encoders)
    assert emu.stats.hangups == 1 and emu.stats.stalls == 1


def test_mismatched_calibration_is_refused(tmp_path):
    arm = FakeArm()
    arm.joint_names = ('a', 'b', 'c', 'd', 'e')
    with pytest.raises(ValueError, match='do not match'):
        DriveEmulator(arm, CAL, tmp_path / 'drive')
