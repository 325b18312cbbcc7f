"""`softarm_sim`: the MuJoCo arm as a ROS 2 node (thin: messages in, SimRunner calls, messages out).

    softarm_sim --ros-args --params-file config/<arm>.yaml

Subscribes `pressure_command` (softarm; gauge kPa, (agonist, antagonist) per joint) or
`joint_command` (planar, limb3d; normalized motor units in [0, 1] per joint, in the order of
`joint_states.name`), both as plain `data` of the right length (empty layout, like
forward_command_controller) or with our layout; and `sim/set_target` (PointStamped in `world`).
Publishes `joint_states`, ground truth
`sim/<object>` (same stamp as each joint_states), `clock`, `camera/<cam>/image_raw` and
`camera_info` (at `camera_rate_hz` of simulated time, if `publish_cameras`),
`camera/<cam>/pose` (latched), `robot_description` (latched URDF, softarm_sim.urdf) and
`diagnostics`. Services `sim/reset` and
`sim/random_target` (std_srvs/Trigger). Bad commands are rejected with a throttled warning
and never reach the physics.

`speed_factor` 0 runs as fast as the compute allows, in lock-step with the cameras (the
physics waits for each frame's render and publish: frames are never behind), with
joint_states, sim/* and clock at most `joint_state_rate_hz` per wall second (and with
every frame; babbling on the trigger, clock at most 10 per wall second: see
`softarm_sim.sim_runner`). `camera/trigger` (std_msgs/Empty) asks for a capture: the frames of the state at
rest after the next command, published with that state (and `camera/captured`, std_msgs/Header
with its stamp, before its frames); `camera/skip_settle` (std_msgs/Empty)
for no frames while the arm settles after the next command, the first again of the state at
rest (see `softarm_sim.sim_runner`). An arm at rest with no new command (a repeated one is a
hold) for 5 s of simulated time shows nothing new: then it runs in real time until the
next command or movement (idle; `idle_periods` in diagnostics counts these).
"""

from __future__ import annotations

import os
import sys

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped, PoseStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Empty, Float64MultiArray, Header, String
from std_srvs.srv import Trigger

from softarm_control.params.sim import NODE_NAME, SimConfig
from softarm_control.ros.runtime import declare_config, health, qos_profile, run
from softarm_control.ros.throttled import ThrottledWarnings
from softarm_core.arms import pressure_driven
from softarm_msgs import convert, names, qos
from softarm_msgs.errors import MessageError
from softarm_sim.arms import make_arm, reachable_targets
from softarm_sim.sim_runner import ArmState, SimRunner
from softarm_sim.urdf import urdf_of_arm


class SimNode(Node):
    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.cfg = declare_config(self, SimConfig)
        cfg = self.cfg
        self.arm = make_arm(cfg.arm, cfg.model)
        self._scratch = make_arm(cfg.arm, cfg.model)       # for sim/random_target
        self._target_rng = np.random.default_rng(cfg.target_seed)
        self._rejected = ThrottledWarnings(self.get_logger(), cfg.warn_throttle_s)  # per topic

        # Guarded publishers: a failed publish is counted and warned about, and the physics
        # and render threads go on (it used to end the physics thread: a simulator alive but
        # publishing nothing).
        self.health = health(self)
        pub = self.health.publisher
        self._joint_pub = pub(JointState, names.JOINT_STATES, qos.STATE)
        self._sim_pubs = {o: pub(PointStamped, names.sim_point(o), qos.STATE)
                          for o in names.OBJECTS}
        self._clock_pub = pub(Clock, names.CLOCK, qos.CLOCK)
        self._diag_pub = pub(DiagnosticArray, names.DIAGNOSTICS, qos.DIAGNOSTICS)
        self._image_pubs = {}
        self._info_pubs = {}
        if cfg.publish_cameras:
            for cam in self.arm.camera_names:
                self._image_pubs[cam] = pub(Image, names.image_raw(cam), qos.IMAGE)
                self._info_pubs[cam] = pub(CameraInfo, names.camera_info(cam), qos.IMAGE)
        self._pose_pubs = {cam: pub(PoseStamped, names.camera_pose(cam), qos.LATCHED)
                           for cam in self.arm.camera_names}
        # The URDF once, latched: robot_state_publisher and RViz show the arm from it.
        self._description_pub = pub(String, names.ROBOT_DESCRIPTION, qos.LATCHED)
        self._description_pub.publish(String(data=urdf_of_arm(self._scratch)))

        on_command = self._on_pressures if pressure_driven(cfg.arm) else self._on_joint_command
        self.create_subscription(Float64MultiArray, names.command_topic(cfg.arm), on_command,
                                 qos_profile(qos.COMMAND))
        self.create_subscription(PointStamped, names.SIM_SET_TARGET, self._on_set_target,
                                 qos_profile(qos.COMMAND))
        self._captured_pub = pub(Header, names.CAMERA_CAPTURED, qos.COMMAND)
        if cfg.publish_cameras:
            self.create_subscription(Empty, names.CAMERA_TRIGGER, self._on_trigger,
                                     qos_profile(qos.COMMAND))
            self.create_subscription(Empty, names.CAMERA_SKIP_SETTLE, self._on_skip_settle,
                                     qos_profile(qos.COMMAND))
        self.create_service(Trigger, names.SIM_RESET, self._on_reset)
        self.create_service(Trigger, names.SIM_RANDOM_TARGET, self._on_random_target)

        self._last_command: np.ndarray | None = None
        self.runner = SimRunner(self.arm, speed_factor=cfg.speed_factor,
                                state_rate_hz=cfg.joint_state_rate_hz,
                                camera_rate_hz=cfg.camera_rate_hz,
                                publish_cameras=cfg.publish_cameras,
                                on_state=self._publish_state, on_frames=self._publish_frames,
                                on_capture=self._publish_capture)
        self._cameras = self.runner.camera_models()
        self._publish_poses()
        self.create_timer(cfg.diagnostics_period_s, self._publish_diagnostics)
        self.runner.start()
        # A physics or render thread that ended on an error will not come back: the process
        # ends (runtime.run), and the launch script stops the graph and names it.
        self.health.watch(lambda: None if self.runner.alive()
                          else f'simulation stopped: {self.runner.error!r}')
        self.get_logger().info(
            f'{cfg.arm}: joints {list(self.arm.joint_names)}, '
            f'cameras {list(self.arm.camera_names)}, '
            f'speed_factor {cfg.speed_factor}{" (lock-step)" if self.runner.lockstep else ""}, '
            f'joint_states every {self.runner.steps_per_state} steps, '
            f'cameras {"at %g Hz" % cfg.camera_rate_hz if cfg.publish_cameras else "off"}')

    # --- commands ----------------------------------------------------------------------

    def _reject(self, what: str, exc: Exception) -> None:
        count = self._rejected.total + 1
        self._rejected.warn(what, f'rejected {what} (never applied; {count} rejected so far): {exc}')

    def _on_joint_command(self, msg: Float64MultiArray) -> None:
        try:
            motor = convert.motor_from_msg(msg, self.arm.n_motors, field='joint_command')
            self.runner.command(lambda arm: arm.apply_motor(motor), self._changed(motor))
        except MessageError as exc:
            self._reject(names.JOINT_COMMAND, exc)

    def _on_pressures(self, msg: Float64MultiArray) -> None:
        try:
            pressures = convert.pressures_from_msg(msg, self.arm.n_motors)
            self.runner.command(lambda arm: arm.apply_pressures(pressures),
                                self._changed(pressures))
        except MessageError as exc:
            self._reject(names.PRESSURE_COMMAND, exc)

    def _changed(self, command: np.ndarray) -> bool:
        """Whether `command` differs from the last one (a repeat is a drive's hold: it does
        not wake an idle lock-step simulator)."""
        changed = self._last_command is None or not np.array_equal(command, self._last_command)
        self._last_command = command
        return changed

    def _on_set_target(self, msg: PointStamped) -> None:
        try:
            if msg.header.frame_id not in ('', names.WORLD_FRAME):
                raise MessageError(f'header.frame_id {msg.header.frame_id!r}: '
                                   f'targets are placed in {names.WORLD_FRAME!r}')
            xyz, _stamp = convert.point_from_msg(msg)
            self.runner.with_arm(lambda arm: arm.place_target(xyz))
        except MessageError as exc:
            self._reject(names.SIM_SET_TARGET, exc)

    def _on_trigger(self, _msg: Empty) -> None:
        self.runner.request_capture()

    def _on_skip_settle(self, _msg: Empty) -> None:
        self.runner.skip_settle()

    def _on_reset(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.runner.reset()
        response.success = True
        response.message = (f'{self.cfg.arm} reset to its home posture '
                            f'at t = {self.runner.stamp_ns} ns')
        return response

    def _on_random_target(self, _request: Trigger.Request,
                          response: Trigger.Response) -> Trigger.Response:
        try:
            point = reachable_targets(self._scratch, 1, self._target_rng)[0]
        except RuntimeError as exc:
            response.success = False
            response.message = str(exc)
            return response
        self.runner.with_arm(lambda arm: arm.place_target(point))
        response.success = True
        response.message = 'target at ' + ' '.join(f'{v:.4f}' for v in point)
        return response

    # --- publishing (physics and render threads) ---------------------------------------

    def _publish_state(self, state: ArmState) -> None:
        stamp = state.stamp_ns
        self._joint_pub.publish(convert.joint_state_to_msg(
            self.arm.joint_names, state.position, state.velocity, stamp, effort=state.effort))
        for obj, pub in self._sim_pubs.items():
            pub.publish(convert.point_to_msg(state.markers[obj], stamp, names.WORLD_FRAME))
        if state.clock:
            self._clock_pub.publish(convert.clock_msg(stamp))

    def _publish_capture(self, stamp_ns: int) -> None:
        self._captured_pub.publish(convert.header(stamp_ns, ''))

    def _publish_frames(self, stamp_ns: int, frames: dict[str, np.ndarray]) -> None:
        for cam, rgb in frames.items():
            frame_id = names.optical_frame(cam)
            model = self._cameras[cam]
            self._image_pubs[cam].publish(convert.image_to_msg(rgb, stamp_ns, frame_id))
            self._info_pubs[cam].publish(convert.camera_info_to_msg(
                model.k, model.width, model.height, stamp_ns, frame_id))

    def _publish_poses(self) -> None:
        stamp = self.runner.stamp_ns
        for cam, model in self._cameras.items():
            self._pose_pubs[cam].publish(convert.pose_to_msg(model.position, model.rotation, stamp,
                                                             names.WORLD_FRAME))

    def _publish_diagnostics(self) -> None:
        s = self.runner.stats
        n_cams = len(self.arm.camera_names)
        ok = self.runner.alive()
        level = DiagnosticStatus.OK if ok else DiagnosticStatus.ERROR
        message = 'running' if ok else f'simulation stopped: {self.runner.error!r}'
        speed_ok = self.cfg.speed_factor == 0 or s.real_time_factor >= 0.9 * self.cfg.speed_factor
        published = self.health.diagnostic_values()
        if ok and published['publish_failing'] != '-':
            level, message = DiagnosticStatus.WARN, f'publish failing: {published["publish_failing"]}'
        elif ok and not speed_ok:
            level, message = DiagnosticStatus.WARN, 'slower than speed_factor'
        values = {
            'arm': self.cfg.arm,
            'sim_time_s': f'{s.sim_time_s:.3f}',
            'real_time_factor': f'{s.real_time_factor:.3f}',
            'joint_states_hz': f'{s.state_rate_hz:.1f}',
            'frames': str(s.frames),
            'frames_dropped': str(s.frames_dropped),
            'captures': str(s.captures),
            'capture_timeouts': str(s.capture_timeouts),
            'settle_skips': str(s.settle_skips),
            'settle_timeouts': str(s.settle_timeouts),
            'states_skipped': str(s.states_skipped),
            'physics_s': f'{s.physics_s:.3f}',
            'render_s': f'{s.render_s:.3f}',
            'ms_per_camera_frame': f'{s.ms_per_camera_frame(n_cams):.1f}',
            'pacer_lag_resets': str(s.lag_resets),
            'idle_periods': str(s.idle_periods),
            'commands_rejected': str(self._rejected.total),
            **published,
        }
        status = DiagnosticStatus(level=level, name='softarm_sim', message=message,
                                  hardware_id=f'mujoco/{self.cfg.arm}',
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header = convert.header(self.runner.stamp_ns, '')
        self._diag_pub.publish(msg)

    def close(self) -> None:
        self.runner.stop()
        self.arm.close()


def main(args: list[str] | None = None) -> int:
    code = run(SimNode, args, name=NODE_NAME)
    # Everything is closed and rclpy is shut down by now. What is left is interpreter
    # finalization, where the C libraries' exit-time destructors (Mesa EGL after the render
    # thread's context, Fast DDS) segfaulted about one exit in three under a loaded test
    # suite ("no Python frame" in the fault handler's dump). Leave without it.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == '__main__':
    sys.exit(main())
