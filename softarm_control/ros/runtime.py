"""What every node of the graph shares: QoS specs to profiles, typed parameters, and `run`.

A node module is thin: it builds its config with `declare_config`, creates its algorithm
object, and translates messages. `run` gives each node the same life cycle (ros2/demos style):
init, spin, clean exit on Ctrl-C and on external shutdown, and a one-line error, not a
traceback, for a bad parameter.

`NodeHealth` (one per node, `health(node)`) is how a node survives a failed publish and how
it dies when it must: a publish that fails is counted and warned about (throttled), and the
loop that published goes on; a node whose core has stopped for good (a publisher failing for
`publish_give_up_s` without one success, a watched thread that died, or `stop_for_good`)
makes `run` end the process with EXIT_CORE_STOPPED, so that the launch scripts stop the
graph and name it, instead of a process alive but dead.
"""

from __future__ import annotations

import faulthandler
import io
import os
import signal
import sys
import threading
import time
import weakref
from collections.abc import Callable
from typing import Any, Generic, TypeVar

import rclpy
import yaml
from rcl_interfaces.msg import ParameterDescriptor
from rclpy._rclpy_pybind11 import RCLError
from rclpy.context import Context
from rclpy.executors import (
    Executor,
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from softarm_control.ros.throttled import Throttle
from softarm_core.config import ConfigError, field_keys, from_params
from softarm_core.paths import config_dir
from softarm_msgs.errors import MessageError
from softarm_msgs.qos import QosSpec

T = TypeVar('T')
MsgT = TypeVar('MsgT')

#: Exit code of a node whose core stopped for good (a bad parameter is 2, Ctrl-C 0).
EXIT_CORE_STOPPED = 3
#: How often `run` looks at the stop flag and the node's health, wall s.
POLL_S = 0.1

#: the command line `run` gave rclpy (None: sys.argv), for `command_line_params`.
_command_line: list[str] | None = None


def qos_profile(spec: QosSpec) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=spec.depth,
        reliability=ReliabilityPolicy.RELIABLE if spec.reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if spec.latched else DurabilityPolicy.VOLATILE)


def declare_config(node: Node, cls: type[T], prefix: str = '') -> T:
    """Declare every field of dataclass `cls` as a parameter and build the validated config.

    Parameters are declared with dynamic typing and no default on the ROS side, so that the
    dataclass stays the one source of defaults and types (checked by `from_params`).

    A plain `-p key:=value` on the command line wins over parameter files, as a user expects
    (`servo_bridge --ros-args --params-file config/hardware.yaml -p port:=/dev/ttyACM0`):
    rclpy alone would let the node's own section of a file shadow it silently. The node says
    at start which file value the command line replaced (`apply_command_line_params`).
    """
    apply_command_line_params(node, prefix)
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


def command_line_params(argv: list[str], node_name: str) -> dict[str, object]:
    """{key: value} of the `-p key:=value` / `--param key:=value` rules in the `--ros-args`
    sections of `argv` that apply to node `node_name`: plain ones, and node-qualified ones
    (`-p node_name:key:=value`), which win over plain ones. The last rule of a key wins.
    Values are read as YAML, as rcl does (`1` int, `1.0` float, `true` bool, `[1, 2]` list).
    """
    plain: dict[str, object] = {}
    qualified: dict[str, object] = {}
    in_ros_args = False
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == '--ros-args':
            in_ros_args = True
        elif arg == '--':
            in_ros_args = False
        elif in_ros_args and arg in ('-p', '--param') and i + 1 < len(argv):
            i += 1
            name, sep, text = argv[i].partition(':=')
            try:
                value = yaml.safe_load(text) if sep else None
            except yaml.YAMLError:
                value = None  # rcl rejects it itself
            if value is not None:
                target, colon, key = name.rpartition(':')
                if not colon:
                    plain[key] = value
                elif target.lstrip('/') == node_name.lstrip('/'):
                    qualified[key] = value
        i += 1
    return {**plain, **qualified}


def apply_command_line_params(node: Node, prefix: str = '') -> dict[str, object]:
    """Make the command line's `-p` rules for keys under `prefix` win over parameter files.

    rclpy merges a file's `/**` section, the plain `-p` rules (which rcl files under `/**`)
    and then the node's own section, so `port: /dev/ttyUSB0` in the `servo_bridge:` section
    of a file shadows `-p port:=/tmp/tty`. Here the command line's value replaces the file's
    in the node's overrides before anything is declared (or is set, for a parameter rclpy
    declared already, like use_sim_time), and the node logs which value it replaced.
    Returns {key: file value replaced} for the keys that were shadowed.
    """
    argv = sys.argv if _command_line is None else _command_line
    overrides = node._parameter_overrides  # no public accessor in rclpy (see declare_config)
    shadowed: dict[str, object] = {}
    for key, value in command_line_params(argv, node.get_name()).items():
        if not key.startswith(prefix):
            continue
        try:
            param = Parameter(key, value=value)
        except (TypeError, ValueError):
            continue  # a list of mixed types: rcl's own value (or its error) stands
        current = overrides.get(key)
        if current is None or _same_value(current.value, param.value):
            continue
        shadowed[key] = current.value
        overrides[key] = param
        if node.has_parameter(key):
            node.set_parameters([param])
        node.get_logger().info(
            f'parameter {key}: -p {key}:={value!r} from the command line replaces '
            f'{current.value!r} from a parameter file (whose node section would shadow a plain -p)')
    return shadowed


def _same_value(a: object, b: object) -> bool:
    if isinstance(a, (list, tuple)) or hasattr(a, 'tolist'):
        a = list(a)  # type: ignore[arg-type]
    if isinstance(b, (list, tuple)) or hasattr(b, 'tolist'):
        b = list(b)  # type: ignore[arg-type]
    return type(a) is type(b) and a == b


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


class NodeHealth:
    """Publish failures and the fatal stop of one node; see the module docstring.

    Thread-safe: physics, render and serial threads publish through it as well as callbacks.
    """

    def __init__(self, node: Node, warn_period_s: float = 5.0,
                 publish_give_up_s: float = 3.0) -> None:
        self._node = weakref.ref(node)
        self._logger = node.get_logger()
        self.warn_period_s = warn_period_s
        self.publish_give_up_s = publish_give_up_s
        self._throttle = Throttle(warn_period_s)
        self._lock = threading.Lock()
        self.publish_failures: dict[str, int] = {}     # topic -> failed publishes so far
        self._failing_since: dict[str, float] = {}     # topic -> monotonic s of the first
        #                                                failure since its last success
        self._watches: list[Callable[[], str | None]] = []
        self._stopped: str | None = None

    # --- publishing --------------------------------------------------------------------

    def publisher(self, msg_type: type[MsgT], topic: str, spec: QosSpec | QoSProfile,
                  **kwargs: Any) -> GuardedPublisher[MsgT]:
        """`node.create_publisher` with the contract's QoS, guarded (see GuardedPublisher)."""
        node = self._node()
        assert node is not None
        profile = qos_profile(spec) if isinstance(spec, QosSpec) else spec
        return GuardedPublisher(node.create_publisher(msg_type, topic, profile, **kwargs), self,
                                node.context)

    def published(self, topic: str) -> None:
        if topic in self._failing_since:
            with self._lock:
                self._failing_since.pop(topic, None)

    def publish_failed(self, topic: str, exc: BaseException) -> None:
        now = time.monotonic()
        with self._lock:
            count = self.publish_failures[topic] = self.publish_failures.get(topic, 0) + 1
            since = self._failing_since.setdefault(topic, now)
        if now - since >= self.publish_give_up_s:
            self.stop_for_good(f'publishing {topic} failed for {now - since:.1f} s without '
                               f'one success ({count} failures): {exc}')
        elif self._throttle.due(topic):
            self._logger.warning(f'publishing {topic} failed ({count} so far; going on): {exc}')

    @property
    def total_publish_failures(self) -> int:
        with self._lock:
            return sum(self.publish_failures.values())

    def diagnostic_values(self) -> dict[str, str]:
        """Key/values for the node's diagnostics."""
        with self._lock:
            failing = sorted(self._failing_since)
            total = sum(self.publish_failures.values())
        return {'publish_failures': str(total), 'publish_failing': ' '.join(failing) or '-'}

    # --- the fatal stop ----------------------------------------------------------------

    def watch(self, check: Callable[[], str | None]) -> None:
        """`check()` is called by `run` every POLL_S from the spin thread; a string it returns
        is the reason the node's core stopped for good (e.g. 'physics thread died: ...')."""
        self._watches.append(check)

    def stop_for_good(self, reason: str) -> None:
        """The core of the node has stopped and will not come back: `run` ends the process
        with EXIT_CORE_STOPPED within POLL_S. Callable from any thread; the first reason
        stays."""
        with self._lock:
            if self._stopped is not None:
                return
            self._stopped = reason
        self._logger.error(f'stopping for good: {reason}')

    @property
    def stopped(self) -> str | None:
        """Why the core stopped for good, or None while it runs (runs the watches)."""
        if self._stopped is None:
            for check in self._watches:
                reason = check()
                if reason is not None:
                    self.stop_for_good(reason)
                    break
        return self._stopped


class GuardedPublisher(Generic[MsgT]):
    """A publisher whose `publish` never raises for a failed publish (rclpy RCLError, e.g. Fast
    DDS's 'cannot publish data', ros2/rmw_fastrtps#313): it is counted in the node's health
    and `publish` returns False. While the node shuts down (context gone) it returns False
    without counting. Everything else is the wrapped rclpy Publisher's."""

    def __init__(self, pub: Publisher, health_: NodeHealth, context: Context) -> None:
        self._pub = pub
        self._health = health_
        self._context = context
        self.topic = pub.topic_name

    def publish(self, msg: MsgT | bytes) -> bool:
        try:
            self._pub.publish(msg)
        except RCLError as exc:
            if self._context.ok():
                self._health.publish_failed(self.topic, exc)
            return False
        self._health.published(self.topic)
        return True

    def __getattr__(self, name: str) -> Any:
        return getattr(self._pub, name)


_HEALTH: weakref.WeakKeyDictionary[Node, NodeHealth] = weakref.WeakKeyDictionary()
_HEALTH_LOCK = threading.Lock()


def health(node: Node) -> NodeHealth:
    """The node's NodeHealth (made on first use, default periods)."""
    with _HEALTH_LOCK:
        found = _HEALTH.get(node)
        if found is None:
            found = _HEALTH[node] = NodeHealth(node)
        return found


#: Environment variable: the executor `run` spins a single-threaded node with, one of
#: EXECUTORS (default 'events').
EXECUTOR_ENV = 'SOFTARM_EXECUTOR'
#: 'events': rclpy's EventsExecutor (C++, rclpy.experimental). The graph's nodes take every
#: joint_states and /clock message; rclpy's Python SingleThreadedExecutor rebuilds its wait
#: set in Python for each, most of what an idle node cost (`python -m
#: softarm_control.bench.graph` prints every node's CPU share). 'single': that one, the
#: fallback should the experimental executor misbehave.
EXECUTORS = ('events', 'single')


def make_executor(node: Node, threads: int = 1) -> Executor:
    """The executor for `node`: MultiThreadedExecutor for threads > 1; SingleThreadedExecutor
    for a node with guard conditions (the EventsExecutor does not take them; a thread of the
    node's own wakes either executor with `create_task`, as the experiment's worker does) or
    with SOFTARM_EXECUTOR=single; else the EventsExecutor. ConfigError naming the variable
    for a value not in EXECUTORS."""
    kind = os.environ.get(EXECUTOR_ENV, '') or EXECUTORS[0]
    if kind not in EXECUTORS:
        raise ConfigError(f'{EXECUTOR_ENV}={kind!r}: expected one of {", ".join(EXECUTORS)}')
    context = node.context
    if threads > 1:
        return MultiThreadedExecutor(num_threads=threads, context=context)
    if kind == 'single' or next(iter(node.guards), None) is not None:
        return SingleThreadedExecutor(context=context)
    return _events_executor(context)


def _events_executor(context: Context) -> Executor:
    """rclpy.experimental.EventsExecutor, whose factory's `faulthandler.enable()` (a Python
    stack with a crash in its C++) raises where stderr has no file descriptor (pytest's
    capture); here the executor is made without the dump there."""
    from rclpy.impl.implementation_singleton import rclpy_implementation
    try:
        faulthandler.enable()
    except (io.UnsupportedOperation, AttributeError, ValueError):
        pass
    executor = rclpy_implementation.EventsExecutor(context)
    context.on_shutdown(executor.wake)     # as rclpy's factory does: a shutdown wakes a spin
    return executor


#: Environment variable: '1' makes `run` stop the node once the process that started it is gone.
EXIT_WITH_PARENT = 'SOFTARM_EXIT_WITH_PARENT'


def run(make_node: Callable[[], Node], args: list[str] | None = None,
        threads: int = 1, name: str | None = None) -> int:
    """Init rclpy, spin the node made by `make_node`, shut down cleanly. Returns an exit code.

    Ctrl-C and SIGTERM are handled here, not by rclpy: rclpy's handler shuts the context down
    from its signal thread while a node's own threads (physics, rendering, serial I/O) may be
    inside `publish`, which deadlocked. Here a signal only asks the spin loop to stop; then
    the node's `close()` stops its threads, and only then is the context shut down.
    A signal that comes while the node is still being built interrupts the build.
    A node whose own work ends sets its `finished` event (a threading.Event attribute, the
    experiment's): the loop ends and the clean-up runs as after a signal. A node whose core
    stopped for good (`NodeHealth`) ends with EXIT_CORE_STOPPED. The last
    line on stderr says how the node ended: `[name] stopped by SIGINT` (SIGTERM), `[name]
    error: core stopped for good: <reason>`, or `[name] error: <bad parameter>`; `name` is
    the node's (remapped) name, or before it is built the default `name` given here (else
    make_node's own name).
    """
    global _command_line
    use_large_frame_transport()
    # Started by a launch script or a test (SOFTARM_EXIT_WITH_PARENT=1): a node whose starter
    # died uncleanly (SIGKILL, a crash) would live on unsupervised, so it stops. The starter
    # is taken now, before the node is built (it may die while the node is being built).
    parent = os.getppid() if os.environ.get(EXIT_WITH_PARENT) == '1' else None
    _command_line = list(args if args is not None else sys.argv)
    rclpy.init(args=_command_line, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    got: list[int] = []
    node = None
    executor = None
    built = False

    def on_signal(signum: int, _frame: object) -> None:
        got.append(signum)
        stop.set()
        if not built:
            raise KeyboardInterrupt

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    code = 0
    last_line = ''
    name = name or getattr(make_node, '__name__', 'node')
    try:
        node = make_node()
        name = node.get_name()   # now: a node that shut its context down cannot tell it later
        built = True
        executor = make_executor(node, threads)
        executor.add_node(node)
        watched = health(node)
        # A node whose own work ends (the experiment) sets `finished`: the loop ends and the
        # clean-up below runs here. Shutting the context down from the node's thread instead
        # races this loop: the executor, waiting, found its handles destroyed (InvalidHandle).
        finished = getattr(node, 'finished', None) or threading.Event()
        next_look = 0.0
        # Short waits so that the stop flag is seen within POLL_S of a signal.
        while not stop.is_set() and not finished.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=POLL_S)
            now = time.monotonic()
            if now < next_look:
                continue
            next_look = now + POLL_S
            if parent is not None and os.getppid() != parent:
                last_line = f'stopped: the process that started it (pid {parent}) is gone'
                break
            reason = watched.stopped
            if reason is not None:
                last_line = f'error: core stopped for good: {reason}'
                code = EXIT_CORE_STOPPED
                break
    except (ConfigError, MessageError, FileNotFoundError) as exc:
        last_line = f'error: {exc}'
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
    if not last_line and got:
        last_line = f'stopped by {signal.Signals(got[0]).name}'
    if last_line:
        print(f'[{name}] {last_line}', file=sys.stderr, flush=True)
    return code
