"""What one message costs a node here: a subscriber with an empty callback, spun as every
node of the graph is (`softarm_control.ros.runtime.make_executor`: the EventsExecutor, short
`spin_once` waits), taking Float64MultiArray (5 values) at 1 and 100 per second from a
publisher in another process; its CPU over 15 s, with psutil.

    python bench/results/graph-2026-12-22/per_message.py [ROS_DOMAIN_ID]

With scripts/env.sh sourced, from the repository root, nothing else running.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import psutil
import rclpy
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray

from softarm_control.ros.runtime import make_executor

PUBLISHER = '''
import sys, time, rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)   # SIGTERM ends it at once
node = Node('per_message_pub')
pub = node.create_publisher(Float64MultiArray, 'per_message', 10)
msg = Float64MultiArray(data=[0.1] * 5)
end = time.monotonic() + seconds
while time.monotonic() < end:
    pub.publish(msg)
    time.sleep(1.0 / rate)
'''


def measure(rate: float, warm_s: float = 5.0, window_s: float = 15.0) -> str:
    pub = subprocess.Popen([sys.executable, '-c', PUBLISHER, str(rate), str(warm_s + window_s + 3)])
    try:
        node = Node('per_message_sub')
        count = [0]
        node.create_subscription(Float64MultiArray, 'per_message',
                                 lambda _m: count.__setitem__(0, count[0] + 1), 10)
        executor = make_executor(node)
        executor.add_node(node)
        proc = psutil.Process()
        start = time.monotonic()
        cpu0 = n0 = t0 = None
        while time.monotonic() - start < warm_s + window_s:
            executor.spin_once(timeout_sec=0.1)
            if t0 is None and time.monotonic() - start >= warm_s:
                cpu0, n0, t0 = sum(proc.cpu_times()[:2]), count[0], time.monotonic()
        wall = time.monotonic() - t0
        cpu = sum(proc.cpu_times()[:2]) - cpu0
        got = count[0] - n0
        executor.remove_node(node)
        node.destroy_node()
        per = f'{1e6 * cpu / got:.0f} us a message' if got else 'no message'
        return (f'{rate:5.0f} msg/s asked: {got / wall:5.1f} msg/s taken, '
                f'{100 * cpu / wall:5.2f} % of a core, {per}')
    finally:
        pub.terminate()
        pub.wait(timeout=10)


def main() -> int:
    rclpy.init()
    try:
        for rate in (1.0, 100.0):
            print(measure(rate), flush=True)
    finally:
        rclpy.shutdown()
    return 0


if __name__ == '__main__':
    if len(sys.argv) > 1:
        os.environ['ROS_DOMAIN_ID'] = sys.argv[1]
    sys.exit(main())
