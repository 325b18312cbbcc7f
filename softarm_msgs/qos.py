"""QoS of the contract, one per kind of traffic, as plain specs (no rclpy import here).

Nodes turn a spec into an rclpy QoSProfile with `softarm_control.ros.runtime.qos_profile`.
"""

from dataclasses import dataclass


@dataclass(frozen=True)
class QosSpec:
    depth: int
    reliable: bool = True
    latched: bool = False  # transient local: late joiners get the last sample


#: joint_states, pixel and world points, sim ground truth: reliable, short history.
STATE = QosSpec(depth=20)
#: motor, joint and pressure commands: reliable, never replayed to late joiners.
COMMAND = QosSpec(depth=10)
#: camera images and camera_info: the newest frame matters, old ones are dropped.
IMAGE = QosSpec(depth=2, reliable=False)
#: camera poses (extrinsics): latched for late joiners, as tf_static would be.
LATCHED = QosSpec(depth=1, latched=True)
#: clock: best effort, depth 1, as rclpy's time source subscribes.
CLOCK = QosSpec(depth=1, reliable=False)
DIAGNOSTICS = QosSpec(depth=10)
#: reports of events (practice progress and outcome): reliable, deep history so that none is
#: dropped, never replayed to late joiners (an old outcome is not news).
EVENTS = QosSpec(depth=100)
