"""The topic contract of softarm_control: names, QoS, and message <-> numpy conversions.

The wire uses standard ROS 2 message types only (docs/design.md, "Topics"); this package owns their
layouts, units and validation. Nobody builds these messages by hand elsewhere.
"""

from softarm_msgs.errors import MessageError

__all__ = ['MessageError']
