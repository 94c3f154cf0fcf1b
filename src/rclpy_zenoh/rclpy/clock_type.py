"""rclpy.clock_type.ClockType."""

from __future__ import annotations

from enum import IntEnum

__all__ = ['ClockType']


class ClockType(IntEnum):
    """Clock types as in rcl."""

    UNINITIALIZED = 0
    ROS_TIME = 1
    SYSTEM_TIME = 2
    STEADY_TIME = 3
