"""Internals of rclpy over Zenoh shared by the entity modules (not public API)."""
