"""Conversions between ROS messages / bag records and the core's numpy event arrays."""
