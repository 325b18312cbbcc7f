"""The Arm API over bridge + pty + emulated drive, on the MuJoCo SoftArm (scaled real time)."""

import numpy as np
import pytest

from softarm_control.drive.bridge import CommandRejected
from softarm_control.drive.bridged_arm import BridgedArm, BridgedArmConfig
from softarm_control.params.servo_bridge import ServoBridgeConfig
from softarm_core.drive_calibration import load_calibration, resolve_calibration_path
from softarm_sim.arms import make_arm

CAL = load_calibration(resolve_calibration_path('drive_calibration.yaml'))


@pytest.fixture
def arm():
    sim = make_arm('softarm')
    # The watchdog's own timing is tested with the bridge (test_bridge, the servo_bridge node);
    # here a test process starved for 0.2 s on a loaded machine must not vent the arm mid-test.
    bridged = BridgedArm(sim, CAL, ServoBridgeConfig(max_kpa=500.0, watchdog_timeout_s=2.0),
                         BridgedArmConfig(speed_factor=10.0))
    yield sim, bridged
    bridged.close()


def test_motor_commands_reach_the_simulator_and_encoders_come_back(arm):
    sim, bridged = arm
    bridged.reset()
    u = np.array([0.8, 0.3, 0.6, 0.4, 0.5])
    bridged.apply_motor(u)
    assert bridged.settle(), 'the arm did not settle through the bridge'
    np.testing.assert_allclose(sim.command_kpa, sim.motor_pressures(u), atol=0.01)
    # Encoders through the drive: the simulator's reading, to the 12-bit resolution and noise.
    np.testing.assert_allclose(bridged.joint_angles(), sim.true_joint_angles(), atol=0.01)
    assert bridged.time_ns > 0.25e9, 'settling takes simulated time'
    d = bridged.bridge.diagnostic(0.0).values
    assert int(d['commands_sent']) >= 2 and d['watchdog_trips'] == '0'


def test_unsafe_commands_are_refused_before_the_wire(arm):
    sim, bridged = arm
    with pytest.raises(CommandRejected, match='outside'):
        bridged.apply_pressures(np.full((5, 2), 600.0))
    # Nothing beyond the limit reached the wire or the arm (a vent may have, which is safe).
    assert np.all(sim.command_kpa <= 500.0), sim.command_kpa
    assert not [r for r in bridged.emulator.received if np.max(r.kpa) > 500]
