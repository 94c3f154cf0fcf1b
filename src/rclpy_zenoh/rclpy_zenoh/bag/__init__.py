"""rosbag2 (version 9, MCAP storage) recording, playback, info and reindexing for rclpy_zenoh.

Bags are written with rosbags' Writer (`StoragePlugin.MCAP`) and read with the `mcap` library's
indexed reader. The verbs of `ros2 bag` (rclpy_zenoh.ros2cli.bag) are thin wrappers over
:class:`Recorder`, :class:`Player`, :func:`format_info` and :func:`reindex`.
"""

from __future__ import annotations

from rclpy_zenoh.bag.errors import BagError, NotABagError, OutputExistsError

__all__ = ['BagError', 'NotABagError', 'OutputExistsError']
