"""What every node of the graph shares: QoS specs to profiles, typed parameters, and `run`.

A node module is thin: it builds its config with `declare_config`, creates its algorithm
object, and translates messages. `run` gives each node the same life cycle (ros2/demos style):
init, spin, clean exit on Ctrl-C and on external shutdown, and a one-line error, not a
traceback, for a bad parameter.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable
from typing import TypeVar

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from softarm_core.config import ConfigError, field_keys, from_params
from softarm_core.paths import config_dir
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
    # rclpy keeps them in a private dict; it has no public accessor (rclcpp has one).
    for key, param in node._parameter_overrides.items():
        if key.startswith(prefix) and key not in values:
            values[key] = param.value
    return from_params(cls, values, prefix=prefix, where=f'node {node.get_name()!r}')


def use_large_frame_transport() -> None:
    """Fast DDS: carry camera frames whole through a large shared-memory segment.

    A 640x480 rgb8 frame (0.9 MB) does not fit Fast DDS's default 512 kB segment and goes
    out as UDP fragments, most of which a loaded machine drops (best-effort image QoS).
    The publisher's profile is what counts, so every node sets it for itself
    (`config/fastdds.xml`, loopback-only UDP), unless the user chose a profile already.
    Must run before rclpy creates the participant (`run` calls it first).
    """
    if os.environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp':
        return
    if {'FASTDDS_DEFAULT_PROFILES_FILE', 'FASTRTPS_DEFAULT_PROFILES_FILE'} & set(os.environ):
        return
    try:
        profile = config_dir() / 'fastdds.xml'
    except FileNotFoundError:
        return
    if profile.is_file():
        os.environ['FASTDDS_DEFAULT_PROFILES_FILE'] = str(profile)


def run(make_node: Callable[[], Node], args: list[str] | None = None,
        threads: int = 1) -> int:
    """Init rclpy, spin the node made by `make_node`, shut down cleanly. Returns an exit code.

    Ctrl-C and SIGTERM are handled here, not by rclpy: rclpy's handler shuts the context down
    from its signal thread while a node's own threads (physics, rendering, serial I/O) may be
    inside `publish`, which deadlocked. Here a signal only asks the spin loop to stop; then
    the node's `close()` stops its threads, and only then is the context shut down.
    A signal that comes while the node is still being built interrupts the build.
    """
    use_large_frame_transport()
    rclpy.init(args=args if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    node = None
    executor = None
    built = False

    def on_signal(_signum: int, _frame: object) -> None:
        stop.set()
        if not built:
            raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    code = 0
    try:
        node = make_node()
        built = True
        executor = (MultiThreadedExecutor(num_threads=threads) if threads > 1
                    else SingleThreadedExecutor())
        executor.add_node(node)
        # Short waits so that the stop flag is seen within 0.1 s of a signal.
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (ConfigError, MessageError, FileNotFoundError) as exc:
        name = node.get_name() if node is not None else getattr(make_node, '__name__', 'node')
        print(f'[{name}] error: {exc}', file=sys.stderr, flush=True)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        built = True  # from here on a second Ctrl-C must not interrupt the clean-up
        # The node's own threads stop first: nothing may publish while rclpy tears down.
        close = getattr(node, 'close', None)
        if close is not None:
            close()
        if executor is not None:
            executor.shutdown(timeout_sec=1.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return code
