"""The rosbag2 recorder of a run: the one `ros2 bag record` command line of `needle run` and of
the launch file (kept apart from needle_bringup.run so the launch file imports nothing heavy)."""

from __future__ import annotations

__all__ = ['record_arguments']


def record_arguments(bag: str, qos_file: str) -> list[str]:
    """The arguments after the ros2 executable: every topic (``-a``) into the MCAP bag folder
    `bag` (which must not exist), stamped with /clock (``--use-sim-time``), each topic recorded
    with the QoS in the YAML file `qos_file` (needle_plant.topics.recorder_qos_overrides)."""
    return [
        'bag',
        'record',
        '-s',
        'mcap',
        '-a',
        '--use-sim-time',
        '--qos-profile-overrides-path',
        qos_file,
        '-o',
        bag,
    ]
