"""Fixtures of the node tests: the rclpy harness."""

from nodes.ros_harness import ros  # noqa: F401
