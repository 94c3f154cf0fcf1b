"""Subset of rosidl_runtime_py (Jazzy) over rclpy_zenoh's message classes.

``message_to_ordereddict``, ``message_to_yaml``, ``set_message_fields`` and the
``utilities.get_message`` / ``get_service`` / ``get_interface`` look-ups, as ros2cli uses them.
"""

from __future__ import annotations

from rclpy_zenoh.typesupport import message_to_ordereddict, message_to_yaml, set_message_fields

__all__ = ['message_to_ordereddict', 'message_to_yaml', 'set_message_fields']
