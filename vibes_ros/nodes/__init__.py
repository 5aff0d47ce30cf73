"""rclpy nodes of vibes_ros: thin glue between topics and the ROS-free core."""
