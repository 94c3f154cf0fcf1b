"""The rosbag2 recorder of a run: the one `ros2 bag record` command line of `needle run` and of
the launch file (kept apart from needle_bringup.run so the launch file imports nothing heavy)."""

from __future__ import annotations

__all__ = ['record_arguments']


def record_arguments(bag: str, qos_file: str, *, storage_file: str | None = None) -> list[str]:
    """The arguments after the ros2 executable: every topic (``-a``) into the MCAP bag folder
    `bag` (which must not exist), stamped with /clock (``--use-sim-time``), each topic recorded
    with the QoS in the YAML file `qos_file` (needle_plant.topics.recorder_qos_overrides), and
    with `storage_file` the MCAP writer options of that YAML file (rosbag2's
    ``--storage-config-file``: chunk compression)."""
    return [
        'bag',
        'record',
        '-s',
        'mcap',
        '-a',
        '--use-sim-time',
        '--qos-profile-overrides-path',
        qos_file,
        *(('--storage-config-file', storage_file) if storage_file else ()),
        '-o',
        bag,
    ]
