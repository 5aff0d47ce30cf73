"""ROS-free core of vibes_ros: event model, codecs, estimation, compensation, simulation, metrics.

Nothing under this package imports rclpy or any ROS message package.
"""
