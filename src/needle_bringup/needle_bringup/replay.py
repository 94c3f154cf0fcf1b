"""`needle replay BAG`: re-publish a recorded run with a /clock, e.g. for another tracker.

Wraps the repo's `ros2 bag play BAG --clock [HZ] -r R [--topics ...] [-l]`. The player then
publishes /clock itself from the bag time, so the recorded /clock is left out of the replayed
topics (two clocks would fight). A tracker started with use_sim_time and trigger:=image can
then run on the recorded /ultrasound/image frames.
"""

from __future__ import annotations

import argparse
import subprocess
from pathlib import Path
from typing import Any

from rich.console import Console

from needle_bringup.argtypes import positive_number
from needle_bringup.errors import NeedleBringupError

__all__ = ['ReplayError', 'add_arguments', 'play_command', 'run']

CLOCK_TOPIC = '/clock'
DEFAULT_CLOCK_HZ = 100.0


class ReplayError(NeedleBringupError, ValueError):
    """A replay request that cannot be carried out (no bag, unknown topics, bad rate)."""


_rate = positive_number('a rate', 'rate must be > 0')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', type=Path, help='bag folder to replay')
    parser.add_argument(
        '--rate', type=_rate, default=1.0, help='playback rate (bag seconds per wall second)'
    )
    parser.add_argument(
        '--topics',
        nargs='+',
        default=None,
        metavar='TOPIC',
        help='only these topics (default: every recorded topic except /clock)',
    )
    parser.add_argument('--loop', action='store_true', help='play the bag again and again')
    parser.add_argument(
        '--clock-hz',
        type=_rate,
        default=DEFAULT_CLOCK_HZ,
        help=f'rate of the /clock the player publishes (default {DEFAULT_CLOCK_HZ:g} Hz)',
    )


def _recorded_topics(bag: Path) -> dict[str, tuple[str, int]]:
    """topic -> (type, count) from the bag's metadata (or its MCAP summary), via rosbags (so
    this works with a real ROS 2 install too)."""
    from rosbags.highlevel import AnyReader

    try:
        with AnyReader([bag]) as reader:
            out: dict[str, tuple[str, int]] = {}
            for conn in reader.connections:
                _type, count = out.get(conn.topic, (conn.msgtype, 0))
                out[conn.topic] = (conn.msgtype, count + int(conn.msgcount))
            return out
    except Exception as err:  # rosbags' AnyReaderError and the file errors under it
        raise ReplayError(f'cannot read bag {str(bag)!r}: {err}') from err


def play_command(
    bag: Path,
    *,
    rate: float = 1.0,
    topics: list[str] | None = None,
    loop: bool = False,
    clock_hz: float = DEFAULT_CLOCK_HZ,
) -> tuple[list[str], dict[str, tuple[str, int]]]:
    """The `ros2 bag play` command line and the topics it will replay.

    Raises:
        ReplayError: no such bag, or a requested topic that it does not hold.
    """
    from needle_bringup.run import _ros2_command

    if not bag.exists():
        raise ReplayError(f'bag {str(bag)!r} does not exist')
    recorded = _recorded_topics(bag)
    if topics:
        wanted = [t if t.startswith('/') else '/' + t for t in topics]
        unknown = [t for t in wanted if recorded and t not in recorded]
        if unknown:
            raise ReplayError(
                f'topic(s) {unknown} are not in {bag}; it holds {", ".join(sorted(recorded))}'
            )
    else:
        wanted = sorted(recorded)
    wanted = [t for t in wanted if t != CLOCK_TOPIC]
    argv = [
        *_ros2_command(),
        'bag',
        'play',
        str(bag),
        '--clock',
        f'{clock_hz:g}',
        '-r',
        f'{rate:g}',
    ]
    if wanted:
        argv += ['--topics', *wanted]
    if loop:
        argv.append('-l')
    return argv, {t: recorded.get(t, ('?', 0)) for t in wanted}


def run(args: argparse.Namespace, console: Console) -> int:
    """`needle replay`; returns the player's exit status."""
    argv, topics = play_command(
        args.bag, rate=args.rate, topics=args.topics, loop=args.loop, clock_hz=args.clock_hz
    )
    console.print(
        f'replaying {args.bag} at x{args.rate:g} with /clock at {args.clock_hz:g} Hz'
        + (' (looping)' if args.loop else '')
    )
    for topic, (type_name, count) in topics.items():
        console.print(f'  {topic}  {type_name}  {count} messages')
    proc: Any = subprocess.Popen(argv)
    try:
        return proc.wait()
    except KeyboardInterrupt:
        # The player got the same SIGINT (same process group) and stops on its own.
        try:
            return proc.wait(timeout=10.0) or 130
        except subprocess.TimeoutExpired:
            proc.kill()
            return 130
