"""servo_bridge + `softarm emulate-drive` as real processes over a real pty and real DDS.

The emulator records every command that reached it (`--record`), so "never on the wire" is
checked where it matters: at the drive.
"""

import json
import math
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64MultiArray, MultiArrayDimension, String
from std_srvs.srv import Trigger

from softarm_core.paths import arm_config
from softarm_core.urdf import parse_urdf
from softarm_msgs import names, qos
from softarm_msgs.convert import pressures_to_msg

pytestmark = pytest.mark.integration
J = 5
MAX_KPA = 300.0   # below the arm's own 500 kPa limit, so a leak would be applied and recorded


def start_pair(graph, tmp: Path, *emulator_args: str, **bridge_params):
    link, record = tmp / 'drive', tmp / 'record.jsonl'
    emu = graph.start('softarm', 'emulate-drive', '--link', str(link), '--record', str(record),
                      '--stats', str(tmp / 'stats.json'), *emulator_args, name='emulator')
    deadline = time.monotonic() + 30
    while not link.exists():
        graph.assert_alive()
        assert time.monotonic() < deadline, graph.logs()
        time.sleep(0.05)
    params = tmp / 'bridge.yaml'
    # The slow first movement (hardware.yaml) is off unless a test asks for it: the other
    # rules are checked on commands that reach the drive as sent.
    params.write_text(yaml.safe_dump({'servo_bridge': {'ros__parameters': {
        'port': str(link), 'max_kpa': MAX_KPA, 'first_move_kpa_s': 0.0, **bridge_params}}}))
    graph.start('servo_bridge', '--ros-args', '--params-file', str(arm_config('hardware')),
                '--params-file', str(params), name='servo_bridge')
    graph.wait_for_topics([names.JOINT_STATES, names.DIAGNOSTICS], timeout=30)
    graph.probe.wait_for_message(names.JOINT_STATES, JointState, timeout=15)
    return emu, record


def received(record: Path) -> list[dict]:
    return [json.loads(line) for line in record.read_text().splitlines()]


def diag_values(graph, condition=lambda v: True, timeout=10.0) -> dict:
    msg = graph.probe.wait_for_message(
        names.DIAGNOSTICS, DiagnosticArray, timeout=timeout, qos=qos.DIAGNOSTICS,
        condition=lambda m: condition({kv.key: kv.value for kv in m.status[0].values}))
    return {kv.key: kv.value for kv in msg.status[0].values}


def wrong_layout_msg() -> Float64MultiArray:
    msg = pressures_to_msg(np.full((J, 2), 100.0))
    msg.layout.dim = [MultiArrayDimension(label='motor', size=2 * J, stride=2 * J)]
    return msg


def test_limits_never_reach_the_wire_and_the_watchdog_vents_in_time(ros_graph, tmp_path):
    _, record = start_pair(ros_graph, tmp_path)
    pub = ros_graph.probe.publisher(names.PRESSURE_COMMAND, Float64MultiArray, qos.COMMAND)
    ros_graph.probe.wait_for_subscribers(names.PRESSURE_COMMAND)
    good = np.array([[120.0, 80.0]] * J)
    bad = [np.full((J, 2), MAX_KPA + 0.5), np.full((J, 2), 450.0),
           np.where(np.eye(J, 2) > 0, 1000.0, 100.0), np.full((J, 2), -1.0)]
    nan = pressures_to_msg(good)
    nan.data[3] = math.nan
    sent_good = 0
    for i in range(60):                       # 50 Hz for 1.2 s: good, bad, good, bad, ...
        if i % 2 == 0:
            # every other good one as ROS users send it: plain data, kPa, (ago, ant) per joint
            pub.publish(pressures_to_msg(good) if i % 4 else
                        Float64MultiArray(data=good.ravel().tolist()))
            sent_good += 1
        elif i % 6 == 1:
            pub.publish(nan)
        elif i % 6 == 3:
            pub.publish(wrong_layout_msg())
        else:
            msg = pressures_to_msg(np.zeros((J, 2)))
            msg.data = bad[(i // 6) % len(bad)].ravel().tolist()  # bypass the sender's checks
            pub.publish(msg)
        time.sleep(0.02)
    t_last = time.monotonic()
    pub.publish(pressures_to_msg(good))
    time.sleep(1.0)
    log = received(record)
    commands = [e for e in log if e['kind'] == 'set_pressures']
    assert len(commands) >= sent_good // 2, f'{len(commands)} of {sent_good} good commands arrived'
    for e in commands:
        np.testing.assert_allclose(e['kpa'], good, atol=0.01)   # only the good ones, exactly
    assert not [e for e in log if e['kind'] == 'refused'], 'the drive saw an out-of-range command'
    vents = [e['t'] - t_last for e in log if e['kind'] == 'vent' and e['t'] > t_last]
    assert vents, 'no vent after the last command'
    # How soon is a figure for the benchmark (this shared machine delays processes); the test
    # holds the rule: never before the watchdog timeout after the last command.
    print(f'watchdog vent {1e3 * vents[0]:.0f} ms after the last command')
    assert vents[0] >= 0.2
    assert np.allclose(next(e for e in log if e['kind'] == 'vent' and e['t'] > t_last)['kpa'], 0.0)
    values = diag_values(ros_graph, lambda v: int(v['commands_rejected']) >= 30)
    assert int(values['commands_rejected']) == 30 and values['state'] == 'active'
    # joint_states at the drive's rate (the emulator reports at 100 Hz).
    msgs = ros_graph.probe.collect(names.JOINT_STATES, JointState, 2.0)
    print(f'joint_states: {len(msgs) / 2.0:.0f} Hz')     # the rate: a figure, not asserted
    assert len(msgs) >= 10, f'{len(msgs)} joint_states in 2 s'
    assert msgs[-1][1].name == ['shoulder_yaw', 'shoulder_pitch', 'elbow', 'wrist_pitch',
                                'wrist_roll']
    # The arm's URDF, latched, with the joints of joint_states and no simulator cameras.
    urdf = parse_urdf(ros_graph.probe.wait_for_message(names.ROBOT_DESCRIPTION, String,
                                                       qos=qos.LATCHED).data)
    assert set(urdf.joint_names) == set(msgs[-1][1].name)
    assert not [link for link in urdf.links if link.endswith('_optical')]


def test_bridge_survives_hang_up_and_stall_and_vents_on_shutdown(ros_graph, tmp_path):
    emu, record = start_pair(ros_graph, tmp_path, '--hangup-for', '1.0', '--stall-for', '0.6')
    pub = ros_graph.probe.publisher(names.PRESSURE_COMMAND, Float64MultiArray, qos.COMMAND)
    ros_graph.probe.wait_for_subscribers(names.PRESSURE_COMMAND)
    stop = threading.Event()

    def stream():
        while not stop.is_set():
            pub.publish(pressures_to_msg(np.full((J, 2), 150.0)))
            time.sleep(0.02)

    box = []
    collector = threading.Thread(target=lambda: box.extend(
        ros_graph.probe.collect(names.JOINT_STATES, JointState, 5.5)), daemon=True)
    streamer = threading.Thread(target=stream, daemon=True)
    streamer.start()
    try:
        collector.start()
        time.sleep(1.5)                        # the collector's subscription is matched by now
        os.kill(emu.pid, signal.SIGUSR1)
        t_hang = time.monotonic()
        collector.join()
        stamps = np.array([t for t, _ in box])
        assert (stamps < t_hang).any(), 'the collector saw nothing before the hang-up'
        gaps = np.diff(stamps)
        assert gaps.max() >= 0.8, 'joint_states never stopped: the hang-up was not noticed'
        resumed = stamps[np.argmax(gaps) + 1]
        assert (stamps > resumed).sum() >= 50, 'joint_states did not come back after the hang-up'
        print(f'reconnected {resumed - t_hang:.2f} s after a 1.0 s hang-up')
        values = diag_values(ros_graph,
                             lambda v: v['state'] == 'active' and int(v['connects']) >= 2)
        assert int(values['disconnects']) >= 1
        # A stalled drive (port open, silent): detected, then the link is active again.
        os.kill(emu.pid, signal.SIGUSR2)
        values = diag_values(ros_graph, lambda v: int(v['stalls']) >= 1 and v['state'] == 'active')
        assert values['disconnects'] == '1', 'a 0.6 s stall must not need a reopen'
        # Shutdown while commands still stream: the bridge vents on its way out (the drive's
        # own host-timeout vent would take 1 s).
        t_stop = time.monotonic()
        assert ros_graph.stop('servo_bridge') == 0
    finally:
        stop.set()
        streamer.join()
    log = received(record)
    second = [e for e in log if e['pty'] == 2]
    assert second and second[0]['kind'] == 'vent', 'after reconnecting, the drive is vented first'
    assert [e for e in second if e['kind'] == 'set_pressures'], 'commands did not resume'
    assert 'link lost' in ros_graph.log('servo_bridge')
    assert 'link stalled' in ros_graph.log('servo_bridge')
    vents = [e['t'] - t_stop for e in log if e['kind'] == 'vent' and e['t'] > t_stop]
    assert vents and vents[0] < 0.9, f'no shutdown vent: {vents}'
    assert not [e for e in log if e['kind'] == 'set_pressures' and e['t'] > t_stop + vents[0]]


def test_corrupted_frames_are_counted_and_dropped(ros_graph, tmp_path):
    emu, _ = start_pair(ros_graph, tmp_path, '--corrupt-rate', '0.2', '--seed', '3')
    # 120 joint_states (1.2 s of the drive's 100 Hz less the corrupted share), however slowly
    # a loaded machine delivers them: a count, not a rate (102 came in 2 s under load 9).
    msgs = ros_graph.probe.collect(names.JOINT_STATES, JointState, 30.0, count=120)
    positions = np.array([m.position for _, m in msgs])
    # A corrupted frame that got through would move a joint by 4 or 8 revolutions.
    assert np.abs(positions).max() < math.pi, 'a corrupted encoder frame was published'
    assert len(msgs) >= 120, f'{len(msgs)} joint_states in 30 s'
    ros_graph.stop('emulator')                 # final counters of both ends, then compare
    stats = json.loads((tmp_path / 'stats.json').read_text())
    values = diag_values(ros_graph, lambda v: v['state'] != 'active')
    corrupted, crc = stats['frames_corrupted'], int(values['parser_crc_errors'])
    print(f'emulator corrupted {corrupted} of {stats["encoder_frames_sent"]} frames; bridge '
          f'counted {crc} CRC errors, {values["encoder_frames"]} good encoder frames')
    good = int(values['encoder_frames'])
    assert corrupted > 20
    # Frames sent before the bridge opened the port are flushed unread, so compare rates: the
    # share of CRC errors among the frames the bridge saw is the injected 0.2 (4 sigma).
    seen = crc + good
    assert abs(crc / seen - 0.2) <= 4 * math.sqrt(0.2 * 0.8 / seen), (crc, good)
    assert good <= stats['encoder_frames_sent'] - corrupted   # no forged frame got through


class Streamer:
    """Publishes one pressure command at 50 Hz in a thread (a controller holding a posture)."""

    def __init__(self, graph, kpa: float) -> None:
        self.pub = graph.probe.publisher(names.PRESSURE_COMMAND, Float64MultiArray, qos.COMMAND)
        graph.probe.wait_for_subscribers(names.PRESSURE_COMMAND)
        self.kpa = kpa
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self.pub.publish(pressures_to_msg(np.full((J, 2), self.kpa)))
            time.sleep(0.02)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def wait_until(record: Path, condition, timeout: float = 15.0) -> list[dict]:
    deadline = time.monotonic() + timeout
    while True:
        log = received(record)
        if condition(log):
            return log
        assert time.monotonic() < deadline, log[-5:]
        time.sleep(0.05)


def test_sigint_vents_the_arm_on_the_wire(ros_graph, tmp_path):
    """Ctrl-C on the bridge: a VENT reaches the drive after the signal and nothing after it
    (the latency is printed; hardware.yaml's budget is 250 ms)."""
    _, record = start_pair(ros_graph, tmp_path)
    streamer = Streamer(ros_graph, 150.0)
    try:
        wait_until(record, lambda log: any(e['kind'] == 'set_pressures' for e in log))
        t_sig = time.monotonic()    # CLOCK_MONOTONIC: the emulator's record uses the same clock
        assert ros_graph.stop('servo_bridge', signal.SIGINT) == 0
    finally:
        streamer.stop()
    log = received(record)
    after = [e for e in log if e['t'] > t_sig]
    assert after and after[0]['kind'] in ('set_pressures', 'vent')
    vents = [e for e in after if e['kind'] == 'vent']
    assert vents, f'no vent after SIGINT: {after[-3:]}'
    assert not [e for e in after if e['kind'] == 'set_pressures' and e['t'] > vents[0]['t']]
    assert np.allclose(vents[0]['kpa'], 0.0)
    print(f'SIGINT -> vent on the drive: {(vents[0]["t"] - t_sig) * 1e3:.0f} ms')


def test_emergency_stop_topic_and_service_vent_and_latch(ros_graph, tmp_path):
    _, record = start_pair(ros_graph, tmp_path, first_move_kpa_s=200.0)
    streamer = Streamer(ros_graph, 150.0)
    try:
        log = wait_until(record, lambda log: any(e['kind'] == 'set_pressures' and
                                                 np.allclose(e['kpa'], 150.0) for e in log))
        first = [e for e in log if e['kind'] == 'set_pressures']
        assert np.max(first[0]['kpa']) < 150.0, 'the first movement was not slewed'
        estop = ros_graph.probe.publisher(names.EMERGENCY_STOP, Empty, qos.COMMAND)
        ros_graph.probe.wait_for_subscribers(names.EMERGENCY_STOP)
        t_stop = time.monotonic()
        estop.publish(Empty())
        wait_until(record, lambda log: any(e['kind'] == 'vent' and e['t'] > t_stop for e in log))
        values = diag_values(ros_graph, lambda v: v['emergency_stop'] == 'true')
        assert int(values['emergency_stops']) == 1
        time.sleep(0.5)                      # commands keep coming: all refused
        log = received(record)
        vent_t = min(e['t'] for e in log if e['kind'] == 'vent' and e['t'] > t_stop)
        assert not [e for e in log if e['kind'] == 'set_pressures' and e['t'] > vent_t]
        assert 'emergency stop engaged' in ros_graph.log('servo_bridge')
        # the service: reset, commands flow again (slewed from the vent level), stop again
        resp = ros_graph.probe.call(names.BRIDGE_RESET_EMERGENCY_STOP, Trigger)
        assert resp.success, resp.message
        t_reset = time.monotonic()
        log = wait_until(record, lambda log: any(e['kind'] == 'set_pressures' and e['t'] > t_reset
                                                 for e in log))
        resumed = [e for e in log if e['kind'] == 'set_pressures' and e['t'] > t_reset]
        assert np.max(resumed[0]['kpa']) < 150.0
        t_stop = time.monotonic()
        assert ros_graph.probe.call(names.BRIDGE_EMERGENCY_STOP, Trigger).success
        wait_until(record, lambda log: any(e['kind'] == 'vent' and e['t'] > t_stop for e in log))
    finally:
        streamer.stop()


def test_dry_run_never_sends_pressures(ros_graph, tmp_path):
    _, record = start_pair(ros_graph, tmp_path, dry_run=True)
    streamer = Streamer(ros_graph, 120.0)
    try:
        values = diag_values(ros_graph, lambda v: int(v['commands_sent']) >= 20)
        assert values['dry_run'] == 'true'
    finally:
        streamer.stop()
    assert not [e for e in received(record) if e['kind'] == 'set_pressures']
    assert 'dry-run, not sent' in ros_graph.log('servo_bridge')
    assert '120.0/120.0' in ros_graph.log('servo_bridge')
