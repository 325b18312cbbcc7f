"""What every node of the graph shares: QoS specs to profiles, typed parameters, and `run`.

A node module is thin: it builds its config with `declare_config`, creates its algorithm
object, and translates messages. `run` gives each node the same life cycle (ros2/demos style):
init, spin, clean exit on Ctrl-C and on external shutdown, and a one-line error, not a
traceback, for a bad parameter.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TypeVar

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from softarm_control.config import ConfigError, field_keys, from_params
from softarm_msgs.errors import MessageError
from softarm_msgs.qos import QosSpec

T = TypeVar('T')


def qos_profile(spec: QosSpec) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.latched else DurabilityPolicy.VOLATILE)


def declare_config(node: Node, cls: type[T], prefix: str = '') -> T:
    """Declare every field of dataclass `cls` as a parameter and build the validated config.

    Parameters are declared with dynamic typing and no default on the ROS side, so that the
    dataclass stays the one source of defaults and types (checked by `from_params`).
    """
    values = {}
    for key, _default in field_keys(cls, prefix).items():
        param = node.declare_parameter(key, None, ParameterDescriptor(dynamic_typing=True))
        if param.value is not None:
            values[key] = param.value
    # Overrides the node was given that no field matches are typos: report them too.
    overrides = node.get_node_parameters_interface().get_parameter_overrides()
    for key, param in overrides.items():
        if key.startswith(prefix) and key not in values and key != 'use_sim_time':
            values[key] = param.value
    return from_params(cls, values, prefix=prefix, where=f'node {node.get_name()!r}')


def run(make_node: Callable[[], Node], args: list[str] | None = None,
        threads: int = 1) -> int:
    """Init rclpy, spin the node made by `make_node`, shut down cleanly. Returns an exit code."""
    rclpy.init(args=args if args is not None else sys.argv)
    node = None
    code = 0
    try:
        node = make_node()
        if threads > 1:
            executor = MultiThreadedExecutor(num_threads=threads)
            executor.add_node(node)
            executor.spin()
        else:
            rclpy.spin(node)
    except (ConfigError, MessageError, FileNotFoundError) as exc:
        name = node.get_name() if node is not None else make_node.__name__
        print(f'[{name}] error: {exc}', file=sys.stderr, flush=True)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            close = getattr(node, 'close', None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
