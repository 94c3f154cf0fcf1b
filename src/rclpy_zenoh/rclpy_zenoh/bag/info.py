"""`ros2 bag info` text in rosbag2's (Jazzy) layout: labels padded to 19 columns."""

from __future__ import annotations

import time
from pathlib import Path

from rclpy_zenoh.bag.metadata import BagContents, data_files

__all__ = ['bag_size', 'format_duration', 'format_file_size', 'format_info', 'format_time_point']

_INDENT = ' ' * 19


def format_file_size(size_bytes: int) -> str:
    """1024-based size with one decimal (bytes without), as rosbag2: '16.4 KiB'."""
    size = float(size_bytes)
    units = ('B', 'KiB', 'MiB', 'GiB', 'TiB')
    index = 0
    while size >= 1024 and index < len(units) - 1:
        size /= 1024
        index += 1
    return f'{size:.0f} {units[index]}' if index == 0 else f'{size:.1f} {units[index]}'


def format_duration(duration_ns: int) -> str:
    """Seconds with nine decimals: '9.899668435'."""
    sec, nsec = divmod(int(duration_ns), 1_000_000_000)
    return f'{sec}.{nsec:09d}'


def format_time_point(stamp_ns: int) -> str:
    """'Jan 24 2024 13:56:48.129813226 (1706101008.129813226)' in local time."""
    sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
    local = time.localtime(sec)
    day = f'{local.tm_mday:2d}'
    date = time.strftime(f'%b {day} %Y', local)
    clock = time.strftime('%H:%M:%S', local)
    return f'{date} {clock}.{nsec:09d} ({sec}.{nsec:09d})'


def bag_size(contents: BagContents) -> int:
    """Bytes of the bag's data files (those listed, else every .mcap in the folder)."""
    folder = Path(contents.path)
    files = [folder / name for name in contents.files if (folder / name).is_file()]
    if not files:
        files = data_files(folder)
    return sum(p.stat().st_size for p in files)


def format_info(contents: BagContents, *, topic_names_only: bool = False) -> str:
    """The text `ros2 bag info` prints (without the trailing newline of print)."""
    topics = contents.topics
    if topic_names_only:
        return '\n'.join(t.name for t in topics)
    lines = ['', 'Files:             ' + (contents.files[0] if contents.files else '')]
    lines += [_INDENT + name for name in contents.files[1:]]
    end_ns = contents.starting_time_ns + contents.duration_ns
    lines += [
        'Bag size:          ' + format_file_size(bag_size(contents)),
        'Storage id:        ' + contents.storage_identifier,
        'ROS Distro:        ' + (contents.ros_distro or 'unknown'),
        'Duration:          ' + format_duration(contents.duration_ns) + 's',
        'Start:             ' + format_time_point(contents.starting_time_ns),
        'End:               ' + format_time_point(end_ns),
        'Messages:          ' + str(contents.message_count),
    ]
    rows = [
        f'Topic: {t.name} | Type: {t.type} | Count: {t.message_count} | '
        f'Serialization Format: {t.serialization_format}'
        for t in topics
    ]
    lines.append('Topic information: ' + (rows[0] if rows else ''))
    lines += [_INDENT + row for row in rows[1:]]
    lines += ['Service:           0', 'Service information: ']
    return '\n'.join(lines)
