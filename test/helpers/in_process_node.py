"""A node built in-process for unit tests: its own rclpy context in a ROS domain of its
own, the arm's parameter file, destroyed and shut down afterwards."""

from __future__ import annotations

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
