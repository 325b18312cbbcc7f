"""A node built in-process for unit tests: its own rclpy context in a ROS domain of its
own, the arm's parameter file, destroyed and shut down afterwards."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TypeVar

import rclpy

from helpers.ros_graph import next_domain_id
from softarm_core.paths import arm_config

N = TypeVar('N')


@contextmanager
def in_process_node(make: Callable[[], N], arm: str = 'planar') -> Iterator[N]:
    """make() under a fresh rclpy context with config/<arm>.yaml as its parameters."""
    rclpy.init(args=['node', '--ros-args', '--params-file', str(arm_config(arm))],
               domain_id=next_domain_id())
    n = None
    try:
        n = make()
        yield n
    finally:
        if n is not None:
            n.destroy_node()
        rclpy.shutdown()


def subscribed_topics(node) -> set[str]:
    """The topics `node` subscribes now, without the leading '/' rclpy gives them."""
    return {s.topic_name.lstrip('/') for s in node.subscriptions}


@contextmanager
def spun(node) -> Iterator[tuple[object, threading.Thread]]:
    """`node` on the executor `runtime.run` would make for it, spun as `run` spins it (short
    spin_once) in a thread of its own: (executor, thread); stopped and removed afterwards."""
    from softarm_control.ros.runtime import make_executor
    executor = make_executor(node)
    executor.add_node(node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.1)

    spinner = threading.Thread(target=spin, daemon=True)
    spinner.start()
    try:
        yield executor, spinner
    finally:
        stop.set()
        spinner.join(timeout=5.0)
        assert not spinner.is_alive(), 'the spinning thread did not stop'
        executor.remove_node(node)
