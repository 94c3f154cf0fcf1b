"""Internals of the drop-in rclpy over Zenoh: wire format, sessions, type support, arguments.

User code imports `rclpy` and the interface packages (`std_msgs.msg`, ...), never this
package directly.
"""
