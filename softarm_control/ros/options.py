"""Nodes driven by command-line options (the bag tools, as `ros2 bag` is): our options before
`--ros-args`, rclpy's from there on.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

import rclpy
from rclpy.signals import SignalHandlerOptions

from softarm_control.ros.runtime import use_large_frame_transport


def split_ros_args(argv: list[str]) -> tuple[list[str], list[str]]:
    """(our arguments, argv for rclpy.init): everything from `--ros-args` on goes to rclpy.

    Not `rclpy.utilities.remove_ros_args`: it would take our `FROM:=TO` remaps for ROS ones.
    """
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        return argv[1:i], [argv[0], *argv[i:]]
    return argv[1:], [argv[0]]


def parse_node_args(parser: argparse.ArgumentParser,
                    args: list[str] | None) -> tuple[argparse.Namespace, list[str]]:
    """(our options parsed by `parser`, argv for `init_rclpy`) from `args` (default sys.argv)."""
    ours, ros_args = split_ros_args(sys.argv if args is None else args)
    return parser.parse_args(ours), ros_args


def init_rclpy(ros_args: list[str]) -> threading.Event:
    """rclpy.init for a node that stops on its own terms; returns the event SIGINT / SIGTERM set.

    rclpy's own handler would shut the context down at once: under a publish in flight
    (bag_replay), or before what the middleware has received is taken (bag_record). Camera
    frames need the large-frame transport (`use_large_frame_transport`), which must be chosen
    before rclpy creates the participant.
    """
    use_large_frame_transport()
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return stop
