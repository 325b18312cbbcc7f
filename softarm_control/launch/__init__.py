"""Support of the `ros2 launch` files in launch/*.launch.py (needs a ROS 2 install with the
`launch` and `launch_ros` packages; nothing else in the package imports it)."""

# The public modules (their own __all__ name what each offers).
__all__ = ['graph']
