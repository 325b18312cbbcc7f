"""`servo_bridge`: pressure_command in, drive frames out; encoder frames in, joint_states out.

Thin: parameters (`config/hardware.yaml`, section `servo_bridge`, see `ServoBridgeConfig`) and
messages are translated to calls of `ServoBridge` (the rules) run by `SerialLink` (the port
thread). joint_states is published from the port thread, once per encoder frame, so it
comes at the drive's rate; diagnostics every `diagnostics_period_s` and on every error.
`pressure_command`: gauge kPa, (agonist, antagonist) per joint, as plain `data` of length
2 x joints (empty layout, like forward_command_controller) or with the `joint` x `chamber`
layout; a bad one is rejected with a throttled warning and never sent to the drive.
Safety (config/hardware.yaml; `ServoBridge` has the rules): pressure limits, the watchdog,
the slow first movement after every vent (`first_move_kpa_s`), `dry_run` (SET_PRESSURES
logged, never sent); any message on `emergency_stop` (std_msgs/Empty) or a call of
`servo_bridge/emergency_stop` (Trigger) vents at once and refuses commands until
`servo_bridge/reset_emergency_stop`; Ctrl-C / SIGTERM vent before the node exits.
`robot_description` (latched): the URDF of the arm behind the drive (`arm`, generated from
its MJCF by softarm_sim.urdf, without the simulator's cameras), for robot_state_publisher.

    servo_bridge --ros-args --params-file config/hardware.yaml -p port:=/tmp/softarm_drive
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Empty, Float64MultiArray, String
from std_srvs.srv import Trigger

from softarm_control.drive.bridge import (
    CommandRejected,
    Event,
    JointReading,
    ServoBridge,
)
from softarm_control.drive.serial_link import SerialLink
from softarm_control.params.servo_bridge import NODE_NAME, ServoBridgeConfig
from softarm_control.ros.runtime import declare_config, health, qos_profile, run
from softarm_core.config import ConfigError
from softarm_core.drive_calibration import (
    CalibrationError,
    load_calibration,
    resolve_calibration_path,
)
from softarm_core.urdf import parse_urdf
from softarm_msgs import names, qos
from softarm_msgs.convert import header, joint_state_to_msg, pressures_from_msg
from softarm_msgs.errors import MessageError
from softarm_sim.urdf import arm_urdf

_LEVELS = (DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR)


class ServoBridgeNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.cfg = declare_config(self, ServoBridgeConfig)
        try:
            cal = load_calibration(resolve_calibration_path(self.cfg.calibration_file))
        except CalibrationError as exc:
            raise ConfigError(f'calibration_file: {exc}') from None
        self.bridge = ServoBridge(self.cfg, cal)
        self._joint_pub = health(self).publisher(JointState, names.JOINT_STATES,
                                                qos_profile(qos.STATE))
        self._diag_pub = health(self).publisher(DiagnosticArray, names.DIAGNOSTICS,
                                               qos_profile(qos.DIAGNOSTICS))
        self.create_subscription(Float64MultiArray, names.PRESSURE_COMMAND, self._on_command,
                                 qos_profile(qos.COMMAND))
        self.create_timer(self.cfg.diagnostics_period_s, self._publish_diagnostics)
        self._publish_description(cal.joint_names)
        self.link = SerialLink(self.bridge, self._on_reading, self._on_event)
        self.create_subscription(Empty, names.EMERGENCY_STOP,
                                 lambda _msg: self.link.emergency_stop(f'{names.EMERGENCY_STOP} topic'),
                                 qos_profile(qos.COMMAND))
        self.create_service(Trigger, names.BRIDGE_EMERGENCY_STOP, self._on_estop)
        self.create_service(Trigger, names.BRIDGE_RESET_EMERGENCY_STOP, self._on_reset_estop)
        self.link.start()
        self.get_logger().info(
            f'drive on {self.cfg.port} at {self.cfg.baud} baud, joints {list(cal.joint_names)}, '
            f'limits [{self.cfg.min_kpa:g}, {self.cfg.max_kpa:g}] kPa, watchdog '
            f'{self.cfg.watchdog_timeout_s * 1e3:.0f} ms -> {self.cfg.safe_vent_kpa:g} kPa, first '
            f'movement {f"at most {self.cfg.first_move_kpa_s:g} kPa/s" if self.cfg.first_move_kpa_s else "unslewed"}'
            f'{", DRY RUN: no pressure is sent" if self.cfg.dry_run else ""}')

    def _on_estop(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        self.link.emergency_stop(f'{names.BRIDGE_EMERGENCY_STOP} service')
        resp.success, resp.message = True, f'vented to {self.cfg.safe_vent_kpa:g} kPa; commands refused'
        return resp

    def _on_reset_estop(self, _req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        resp.success = self.link.reset_emergency_stop()
        resp.message = 'commands accepted again' if resp.success else 'no emergency stop was engaged'
        return resp

    def _publish_description(self, joints: tuple[str, ...]) -> None:
        try:
            urdf = arm_urdf(self.cfg.arm, cameras=False)
        except ValueError as exc:
            raise ConfigError(f'arm: {exc}') from None
        missing = sorted(set(joints) - set(parse_urdf(urdf).joint_names))
        if missing:
            self.get_logger().warning(f'the URDF of arm {self.cfg.arm!r} has no joint(s) {missing} '
                                      'of the calibration: RViz cannot show them')
        self._description_pub = health(self).publisher(String, names.ROBOT_DESCRIPTION,
                                                      qos_profile(qos.LATCHED))
        self._description_pub.publish(String(data=urdf))

    def _on_command(self, msg: Float64MultiArray) -> None:
        try:
            pressures = pressures_from_msg(msg, self.bridge.cal.n_joints)
        except MessageError as exc:
            self.link.reject(str(exc))
            self._warn_rejected(str(exc))
            return
        try:
            self.link.command(pressures)
        except CommandRejected as exc:
            self._warn_rejected(str(exc))

    def _warn_rejected(self, reason: str) -> None:
        self.get_logger().warning(f'pressure_command rejected, not sent to the drive: {reason}',
                                  throttle_duration_sec=self.cfg.warn_throttle_s)

    def _on_reading(self, reading: JointReading) -> None:
        msg = joint_state_to_msg(self.bridge.cal.joint_names, reading.position, reading.velocity,
                                 self.get_clock().now().nanoseconds)
        try:
            self._joint_pub.publish(msg)
        except RuntimeError:  # the context went down under the port thread at shutdown
            pass

    def _on_event(self, event: Event) -> None:
        # One call site per severity: rclpy refuses to change a call site's severity.
        if event.level == 'info':
            self.get_logger().info(event.text)
        elif event.level == 'warn':
            self.get_logger().warning(event.text)
        else:
            self.get_logger().error(event.text)
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        d = self.link.diagnostic()
        status = DiagnosticStatus(level=_LEVELS[d.level], name='servo_bridge: drive link',
                                  message=d.message, hardware_id=self.cfg.port,
                                  values=[KeyValue(key=k, value=v) for k, v in
                                          {**d.values, **health(self).diagnostic_values()}.items()])
        msg = DiagnosticArray(header=header(self.get_clock().now().nanoseconds, ''),
                              status=[status])
        try:
            self._diag_pub.publish(msg)
        except RuntimeError:
            pass

    def close(self) -> None:
        """Vent to the safe pressure and close the port (called by `run` on every exit)."""
        self.link.stop()


def main(args: list[str] | None = None) -> int:
    return run(ServoBridgeNode, args, name=NODE_NAME)


if __name__ == '__main__':
    sys.exit(main())
