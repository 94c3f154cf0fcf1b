"""The `ros2` command of rclpy_zenoh: the verbs of ros2cli over the same graph and wire."""
