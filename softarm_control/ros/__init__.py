"""What the nodes share with rclpy: the node runtime and a probe into a running graph."""
