"""ROS 2 nodes (rclpy): thin translators between messages and the ROS-free core."""
