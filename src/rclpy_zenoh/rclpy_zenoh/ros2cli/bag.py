"""``ros2 bag record | play | info | reindex``: rosbag2 (version 9, MCAP) on rclpy_zenoh.

Errors are rosbag2's one-line messages (``[ERROR] [ros2bag]: ...``) returned as strings, which
ros2cli prints on stderr with exit code 1. ``record`` and ``play`` stop cleanly on SIGINT or
SIGTERM (exit 0); a recording stopped that way is a complete bag with metadata.yaml.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path
from typing import Any

__all__ = ['add_arguments', 'info_verb', 'main', 'play_verb', 'record_verb', 'reindex_verb']

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _error(text: str) -> str:
    return f'[ERROR] [ros2bag]: {text}'


def _log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def add_arguments(subparsers: Any) -> None:
    """Add the ``bag`` command and its verbs to the top-level ``ros2`` subparsers."""
    parser = subparsers.add_parser('bag', help='Various rosbag related sub-commands')
    verbs = parser.add_subparsers(dest='verb', metavar='Call `ros2 bag <command> -h`')

    p = verbs.add_parser('record', help='Record ROS data to a bag')
    p.add_argument('topics_positional', nargs='*', metavar='topics', help='Topics to record')
    p.add_argument('--topics', nargs='+', default=[], help='Space-delimited list of topics')
    p.add_argument('-a', '--all', action='store_true', help='Record all topics')
    p.add_argument(
        '--all-topics',
        action='store_true',
        dest='all_topics_flag',
        help='Record all topics (same as -a)',
    )
    p.add_argument('-o', '--output', help='Destination of the bagfile to create')
    p.add_argument('-s', '--storage', default='mcap', help="Storage identifier (only 'mcap')")
    p.add_argument('--use-sim-time', action='store_true', help='Stamp messages with /clock time')
    p.add_argument(
        '--include-hidden-topics', action='store_true', help='Also record hidden topics (with -a)'
    )
    p.add_argument('-x', '--exclude-topics', nargs='+', default=[], help='Topics not to record')
    p.add_argument(
        '--qos-profile-overrides-path',
        metavar='FILE',
        default=None,
        help='YAML of per-topic QoS (history, depth, reliability, durability) to subscribe '
        'with, as rosbag2',
    )
    from rclpy_zenoh.bag.storage import PRESET_PROFILES

    p.add_argument(
        '--storage-preset-profile',
        default=PRESET_PROFILES[0][0],
        choices=[name for name, _ in PRESET_PROFILES],
        help='Select a preset configuration for storage plugin "mcap". Settings in this '
        'profile can still be overridden by --storage-config-file. Profiles: '
        + '; '.join(f'{name}: {text}' for name, text in PRESET_PROFILES),
    )
    p.add_argument(
        '--storage-config-file',
        metavar='FILE',
        default=None,
        help='YAML of MCAP writer options (McapWriterOptions: compression None|Zstd|Lz4, '
        'compressionLevel Fastest|Fast|Default|Slow|Slowest, chunkSize in bytes), overlaid on '
        'the preset profile',
    )
    p.add_argument(
        '--compression-mode',
        default='none',
        choices=['none', 'file', 'message'],
        help='Choose mode of compression for the storage. Default: %(default)s. The mcap '
        'storage compresses chunks instead: see --storage-preset-profile',
    )
    p.add_argument(
        '--compression-format',
        default='',
        choices=['zstd'],
        help='Choose the compression format/algorithm. Has no effect if no compression mode '
        'is chosen.',
    )
    p.add_argument(
        '--stop-after',
        type=float,
        default=None,
        metavar='SECONDS',
        help='Stop recording after this many seconds (rclpy_zenoh extension)',
    )
    p.set_defaults(func=record_verb)

    p = verbs.add_parser('play', help='Play back ROS data from a bag')
    p.add_argument('bag_path', help='Bag to open')
    p.add_argument('-r', '--rate', type=float, default=1.0, help='Rate of playback')
    p.add_argument('-l', '--loop', action='store_true', help='Enables loop playback')
    p.add_argument('--topics', nargs='+', default=[], help='Topics to replay')
    p.add_argument(
        '--clock',
        type=float,
        nargs='?',
        const=40.0,
        default=0.0,
        help='Publish /clock at this frequency in Hz (default 40 when given)',
    )
    p.add_argument(
        '-d', '--delay', type=float, default=0.0, help='Sleep this many seconds before play'
    )
    p.add_argument('-m', '--remap', nargs='+', default=[], help='Topic remaps from:=to')
    p.add_argument('-s', '--storage', default='', help="Storage identifier (only 'mcap')")
    p.set_defaults(func=play_verb)

    p = verbs.add_parser('info', help='Print information about a bag to the screen')
    p.add_argument('bag_path', help='Bag to open')
    p.add_argument('-t', '--topic-name', action='store_true', help='Only display topic names')
    p.add_argument('-s', '--storage', default='', help="Storage identifier (only 'mcap')")
    p.set_defaults(func=info_verb)

    p = verbs.add_parser('reindex', help='Reconstruct metadata file for a bag')
    p.add_argument('bag_path', help='Bag folder to reindex')
    p.add_argument('-s', '--storage', default='mcap', help="Storage identifier (only 'mcap')")
    p.set_defaults(func=reindex_verb)

    parser.set_defaults(func=lambda _args: parser.print_help() or 0)


class _StopOnSignal:
    """Route SIGINT/SIGTERM to an Event for the duration of a verb.

    The handlers stay in place after the verb (the process is about to exit): a signal that
    arrives late, or whose Python handler runs only after the verb returned, then sets the
    event instead of raising KeyboardInterrupt while the interpreter finalises.
    """

    def __init__(self) -> None:
        self.event = threading.Event()
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> threading.Event:
        for sig in _STOP_SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handler)
        return self.event

    def _handler(self, signum: int, frame: Any) -> None:
        self.event.set()

    def __exit__(self, *exc: object) -> None:
        self.event.set()


def _check_storage(storage: str) -> str | None:
    if storage and storage != 'mcap':
        return _error(f"Unsupported storage '{storage}': rclpy_zenoh writes and reads mcap only")
    return None


def record_verb(args: argparse.Namespace) -> int | str:
    """``ros2 bag record``."""
    # rclpy and the message layer load before the first line (as the ros2 CLI loads rclpy
    # before it prints): a stop after that line then waits for one start-up phase at most
    import rclpy.node  # noqa: F401
    from rclpy_zenoh.bag.errors import BagError, BagWriteError
    from rclpy_zenoh.bag.recorder import (
        Recorder,
        RecorderOptions,
        default_output_name,
        load_qos_overrides,
    )
    from rclpy_zenoh.bag.storage import load_storage_config, writer_options

    with _StopOnSignal() as stop:
        if (bad := _check_storage(args.storage)) is not None:
            return bad
        topics = tuple(args.topics) + tuple(args.topics_positional)
        all_topics = bool(args.all or args.all_topics_flag)
        if not all_topics and not topics:
            return _error('Invalid choice: Must specify topic(s) to record or --all')
        if (bad := _check_compression(args)) is not None:
            return bad
        output = Path(args.output or default_output_name())
        try:
            overrides = (
                load_qos_overrides(args.qos_profile_overrides_path)
                if args.qos_profile_overrides_path
                else {}
            )
            config = (
                load_storage_config(args.storage_config_file) if args.storage_config_file else {}
            )
            writer = writer_options(args.storage_preset_profile, config)
        except BagError as err:
            return _error(str(err))
        options = RecorderOptions(
            output=output,
            topics=tuple(_absolute(t) for t in topics),
            all_topics=all_topics,
            use_sim_time=args.use_sim_time,
            include_hidden_topics=args.include_hidden_topics,
            exclude=tuple(_absolute(t) for t in args.exclude_topics),
            qos_overrides=overrides,
            writer=writer,
        )
        recorder = Recorder(options, log=_log)
        try:
            recorder.open()
        except (BagError, OSError) as err:
            return _error(str(err))
        failure = None
        try:
            if not stop.is_set():
                _log('[INFO] [rosbag2_recorder]: Listening for topics...')
                if recorder.start_node(stop):
                    _log(f"[INFO] [rosbag2_recorder]: Recording to '{output}'")
                    _log(f'[INFO] [rosbag2_recorder]: MCAP chunks: {writer.describe()}')
                    recorder.run(stop, duration_s=args.stop_after)
        except BagWriteError as err:
            failure = err
        finally:
            try:
                recorder.close()
            except BagWriteError as err:
                failure = failure or err
        if failure is not None:
            _log(f'[ERROR] [rosbag2_recorder]: {failure}')
            return 1
        _log('[INFO] [rosbag2_recorder]: Recording stopped')
    return 0


def _check_compression(args: argparse.Namespace) -> str | None:
    """rosbag2's checks of --compression-mode / --compression-format with the mcap storage."""
    if args.compression_format and args.compression_mode == 'none':
        return _error(
            'Invalid choice: Cannot specify compression format without a compression mode.'
        )
    if args.compression_mode == 'message':
        return _error(
            'MCAP storage plugin does not support message compression, consider using chunk '
            "compression by setting `compression: 'Zstd'` in storage config"
        )
    if args.compression_mode == 'file':
        # rosbag2 would write a .mcap.zstd file, which Foxglove and the mcap readers cannot open
        return _error(
            "compression mode 'file' is not supported by this recorder (a .mcap.zstd file is "
            'unreadable by MCAP tools); use --storage-preset-profile zstd_fast or zstd_small '
            '(MCAP chunk compression)'
        )
    return None


def _absolute(topic: str) -> str:
    return topic if topic.startswith('/') else '/' + topic


def play_verb(args: argparse.Namespace) -> int | str:
    """``ros2 bag play``."""
    from rclpy_zenoh.bag.errors import BagError
    from rclpy_zenoh.bag.player import Player, PlayerOptions, parse_remaps

    if (bad := _check_storage(args.storage)) is not None:
        return bad
    path = Path(args.bag_path)
    if not path.exists():
        return _error(f"Bag path '{path}' does not exist!")
    with _StopOnSignal() as stop:
        try:
            options = PlayerOptions(
                bag=path,
                rate=args.rate,
                loop=args.loop,
                topics=tuple(_absolute(t) for t in args.topics),
                clock_hz=args.clock or 0.0,
                delay_s=max(0.0, args.delay),
                remaps={_absolute(k): _absolute(v) for k, v in parse_remaps(args.remap).items()},
            )
            player = Player(options, log=_log)
        except (BagError, OSError) as err:
            return _error(str(err))
        count = player.play(stop)
    _log(f'[INFO] [rosbag2_player]: Playback done: {count} messages')
    return 0


def info_verb(args: argparse.Namespace) -> int | str:
    """``ros2 bag info``."""
    from rclpy_zenoh.bag.contents import load_bag
    from rclpy_zenoh.bag.errors import BagError
    from rclpy_zenoh.bag.info import format_info

    if (bad := _check_storage(args.storage)) is not None:
        return bad
    path = Path(args.bag_path)
    if not path.exists():
        return _error(f"Bag path '{path}' does not exist!")
    try:
        contents = load_bag(path)
    except (BagError, OSError) as err:
        return _error(str(err))
    print(format_info(contents, topic_names_only=args.topic_name))
    return 0


def reindex_verb(args: argparse.Namespace) -> int | str:
    """``ros2 bag reindex``: rebuild metadata.yaml (and a truncated file's index)."""
    from rclpy_zenoh.bag.errors import BagError
    from rclpy_zenoh.bag.reindex import reindex

    if (bad := _check_storage(args.storage)) is not None:
        return bad
    path = Path(args.bag_path)
    if not path.is_dir():
        return _error(f"Bag path '{path}' does not exist or is not a folder!")
    try:
        contents = reindex(path)
    except (BagError, OSError) as err:
        return _error(str(err))
    _log(f"[INFO] [ros2bag]: Reindexed '{path}': {contents.message_count} messages")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m rclpy_zenoh.ros2cli.bag VERB ...`` (the verbs without the rest of ros2)."""
    parser = argparse.ArgumentParser(prog='ros2')
    add_arguments(parser.add_subparsers(dest='command'))
    args = parser.parse_args(['bag', *(sys.argv[1:] if argv is None else argv)])
    rc = args.func(args)
    if isinstance(rc, str):
        print(rc, file=sys.stderr)
        return 1
    return int(rc or 0)


if __name__ == '__main__':
    sys.exit(main())
