"""The executables of the graph: one thin rclpy module per node."""
