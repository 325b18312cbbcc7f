"""Test helpers: real processes in an isolated ROS domain, and malformed bags."""
