"""What the nodes share with rclpy: the node runtime and a probe into a running graph."""

# The public modules (their own __all__ name what each offers).
__all__ = ['camera_info', 'graph_probe', 'options', 'runtime', 'shared_memory', 'throttled']
