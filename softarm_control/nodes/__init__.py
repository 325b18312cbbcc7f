"""The executables of the graph: one thin rclpy module per node."""

# The public modules (their own __all__ name what each offers).
__all__ = ['bag_record', 'bag_replay', 'camera', 'cerebellar_corrector', 'experiment',
           'servo_bridge', 'sim', 'sofm_controller', 'target_detector', 'viewer']
