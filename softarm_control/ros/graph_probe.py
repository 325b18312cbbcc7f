"""A probe into a running graph: wait for topics, take messages, call services.

Used by the integration tests, the launch scripts (`softarm wait-topics`) and the
experiment supervisor. It owns its own rclpy Context (so it can join any ROS_DOMAIN_ID
without touching the process-wide default) and spins it in a background thread, so the
calls below are plain blocking functions with timeouts.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

import rclpy
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.context import Context
from rclpy.exceptions import InvalidHandle
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python

from softarm_control.ros.runtime import qos_profile
from softarm_msgs.qos import STATE, QosSpec


class GraphTimeout(TimeoutError):
    """What was waited for did not happen in time; the text says what."""


class GraphProbe:
    """A node in its own context on `domain_id`, spun in a daemon thread."""

    def __init__(self, domain_id: int | None = None, name: str = 'graph_probe') -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node(name, context=self.context)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self.error: BaseException | None = None
        self._closing = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        """Spin until closed. The callers create and destroy subscriptions from their own
        thread; when one is destroyed just as the executor adds it (or its QoS event
        handlers) to a wait set, rclpy raises InvalidHandle out of `spin`. That is a race,
        not an end: the next wait set is built without it. It used to end this thread
        silently, leaving a probe alive but deaf: CI stop 34's wait for robot_description
        timed out, and a graph test's probe never heard the practice reports (test
        test/unit/ros/test_graph_probe.py)."""
        while True:
            try:
                self._executor.spin()
                return
            except InvalidHandle:
                continue
            except Exception as exc:  # noqa: BLE001 - kept for the waits to name it
                if self.context.ok() and not self._closing.is_set():
                    self.error = exc
                return

    def _ended(self) -> str:
        """'' while the executor runs; else why the probe hears nothing any more."""
        if self._thread.is_alive():
            return ''
        return f' (the probe\'s executor ended: {self.error!r})'

    def close(self) -> None:
        self._closing.set()
        self._executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=2.0)

    def __enter__(self) -> GraphProbe:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- discovery ---------------------------------------------------------------------------

    def published_topics(self) -> dict[str, list[str]]:
        """{'/name': [types]} of every topic with at least one publisher."""
        out = {}
        for topic, types in self.node.get_topic_names_and_types():
            if self.node.count_publishers(topic) > 0:
                out[topic] = types
        return out

    def wait_for_topics(self, topics: Iterable[str], timeout: float = 30.0,
                        publisher: bool = True) -> list[str]:
        """Until every topic (relative names are taken as absolute) has a publisher, or with
        publisher=False is in the graph at all (a subscription alone counts); returns every
        topic then listed."""
        wanted = {t if t.startswith('/') else '/' + t for t in topics}
        deadline = time.monotonic() + timeout
        while True:
            listed = list(self.published_topics()) if publisher else \
                [t for t, _ in self.node.get_topic_names_and_types()]
            missing = wanted - set(listed)
            if not missing:
                return listed
            if time.monotonic() > deadline:
                what = 'no publisher' if publisher else 'not in the graph'
                raise GraphTimeout(f'{what} after {timeout:.0f} s for: {sorted(missing)}')
            time.sleep(0.1)

    # --- messages ----------------------------------------------------------------------------

    def collect(self, topic: str, msg_type: type, duration: float,
                qos: QosSpec = STATE, count: int | None = None,
                until: Callable[[list[tuple[float, Any]]], bool] | None = None,
                ) -> list[tuple[float, Any]]:
        """Every message on `topic` for `duration` s, as (monotonic receive time, msg); with
        `count`, until `count` messages came, with `until`, until until(got so far) is true
        (looked at with every message and every 0.05 s; `duration` is then the bound): an
        end that does not depend on how fast a loaded machine delivers them."""
        got: list[tuple[float, Any]] = []
        enough = threading.Event()

        def on_msg(msg: Any) -> None:
            got.append((time.monotonic(), msg))
            if count is not None and len(got) >= count:
                enough.set()

        sub = self.node.create_subscription(msg_type, topic, on_msg, qos_profile(qos))
        try:
            if until is None:
                enough.wait(duration)
            else:
                deadline = time.monotonic() + duration
                while not enough.is_set() and not until(list(got)) \
                        and time.monotonic() < deadline:
                    enough.wait(0.05)
        finally:
            self.node.destroy_subscription(sub)
        return got

    def wait_for_message(self, topic: str, msg_type: type, timeout: float = 10.0,
                         qos: QosSpec = STATE, condition=None) -> Any:
        """The first message on `topic` (that satisfies `condition(msg)`, if given)."""
        event = threading.Event()
        box: list[Any] = []

        def on_msg(msg: Any) -> None:
            if not event.is_set() and (condition is None or condition(msg)):
                box.append(msg)
                event.set()

        sub = self.node.create_subscription(msg_type, topic, on_msg, qos_profile(qos))
        try:
            if not event.wait(timeout):
                raise GraphTimeout(f'no message on {topic} within {timeout:.0f} s{self._ended()}')
        finally:
            self.node.destroy_subscription(sub)
        return box[0]

    def wait_for_messages(self, topics: dict[str, tuple[type, QosSpec]],
                          timeout: float = 30.0) -> dict[str, Any]:
        """One message on every topic of `topics` ({name: (type, qos)}), all subscribed at
        once, so that one slow discovery does not eat the others' time. {name: first msg}."""
        got: dict[str, Any] = {}
        done = threading.Event()

        def on_msg(topic: str, msg: Any) -> None:
            got.setdefault(topic, msg)
            if len(got) == len(topics):
                done.set()

        subs = [self.node.create_subscription(msg_type, topic,
                                              lambda m, t=topic: on_msg(t, m), qos_profile(spec))
                for topic, (msg_type, spec) in topics.items()]
        try:
            if not done.wait(timeout):
                missing = sorted(set(topics) - set(got))
                raise GraphTimeout(f'no message within {timeout:.0f} s on: {missing}{self._ended()}')
        finally:
            for sub in subs:
                self.node.destroy_subscription(sub)
        return got

    def publisher(self, topic: str, msg_type: type, qos: QosSpec = STATE):
        return self.node.create_publisher(msg_type, topic, qos_profile(qos))

    def wait_for_subscribers(self, topic: str, count: int = 1, timeout: float = 10.0) -> None:
        deadline = time.monotonic() + timeout
        while self.node.count_subscribers(topic) < count:
            if time.monotonic() > deadline:
                raise GraphTimeout(f'no subscriber on {topic} within {timeout:.0f} s')
            time.sleep(0.05)

    # --- services ----------------------------------------------------------------------------

    def call(self, name: str, srv_type: type, request: Any = None, timeout: float = 10.0) -> Any:
        """Call service `name` and return its response."""
        client = self.node.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                raise GraphTimeout(f'service {name} not available within {timeout:.0f} s')
            future = client.call_async(request if request is not None else srv_type.Request())
            deadline = time.monotonic() + timeout
            while not future.done():
                if time.monotonic() > deadline:
                    raise GraphTimeout(f'service {name} did not answer within {timeout:.0f} s')
                time.sleep(0.01)
            return future.result()
        finally:
            self.node.destroy_client(client)

    # --- parameters, through the standard parameter services (as `ros2 param dump`) ---------

    def parameters(self, node: str, timeout: float = 10.0) -> dict[str, Any]:
        """{name: value} of every parameter of `node` that has a value (ListParameters, then
        GetParameters, as `ros2 param dump` does). Arrays come as lists."""
        node = '/' + node.lstrip('/')
        listed = self.call(f'{node}/list_parameters', ListParameters, timeout=timeout)
        names = sorted(listed.result.names)
        reply = self.call(f'{node}/get_parameters', GetParameters,
                          GetParameters.Request(names=names), timeout=timeout)
        out: dict[str, Any] = {}
        for name, value in zip(names, reply.values):
            py = parameter_value_to_python(value)
            if py is not None:  # NOT_SET: `ros2 param dump` leaves it out too
                out[name] = list(py) if isinstance(py, (list, tuple)) or hasattr(py, 'tolist') \
                    else py
        return out
