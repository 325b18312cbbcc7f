"""Fault injection into a real node process (tests only): put this directory on PYTHONPATH
and set SOFTARM_FAULT_PUBLISH='EXE TOPIC once@N' (the N-th publish on TOPIC raises the
RCLError Fast DDS gives, ros2/rmw_fastrtps#313) or 'EXE TOPIC always@N' (every publish from
the N-th on raises). Only the process whose executable is EXE is touched."""

import os
import sys

_spec = os.environ.get('SOFTARM_FAULT_PUBLISH', '').split()
if len(_spec) == 3 and os.path.basename(sys.argv[0]) == _spec[0]:
    import threading

    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.publisher import Publisher

    _topic, (_mode, _n) = _spec[1], _spec[2].split('@')
    _count = [0]
    _lock = threading.Lock()
    _publish = Publisher.publish

    def publish(self, msg):  # noqa: ANN001 - the patched rclpy method
        if self.topic_name == _topic:
            with _lock:
                _count[0] += 1
                k = _count[0]
            if k == int(_n) or (_mode == 'always' and k > int(_n)):
                raise RCLError('Failed to publish: cannot publish data (injected)')
        return _publish(self, msg)

    Publisher.publish = publish
