"""The bag player: publishes a bag's serialized messages with the recorded QoS and timing.

Messages come from the `mcap` library's indexed reader in log-time order and are published as
recorded (CDR bytes, no re-serialization) at their recorded spacing divided by `rate`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rclpy_zenoh.bag.contents import load_bag
from rclpy_zenoh.bag.errors import BagError
from rclpy_zenoh.bag.metadata import BagContents, data_files, qos_profile_from_dict

__all__ = ['Player', 'PlayerOptions', 'parse_remaps']

# Longest wait for our own publishers to show in the graph before the first message (s).
DISCOVERY_WAIT_S = 2.0
# Default /clock rate of `--clock` without a value (rosbag2's 40 Hz).
DEFAULT_CLOCK_HZ = 40.0


def parse_remaps(rules: list[str]) -> dict[str, str]:
    """{'from': 'to'} from 'from:=to' rules.

    Raises:
        BagError: a rule without ':='.
    """
    remaps = {}
    for rule in rules:
        source, sep, target = rule.partition(':=')
        if not sep or not source or not target:
            raise BagError(f"Invalid remap rule '{rule}': expected from:=to")
        remaps[source] = target
    return remaps


@dataclass
class PlayerOptions:
    """How to play a bag."""

    bag: Path
    rate: float = 1.0
    loop: bool = False
    topics: tuple[str, ...] = ()
    clock_hz: float = 0.0
    delay_s: float = 0.0
    remaps: dict[str, str] = field(default_factory=dict)


class Player:
    """Plays one bag folder; :meth:`play` returns when done (or stopped)."""

    def __init__(self, options: PlayerOptions, *, log: Callable[[str], None] | None = None) -> None:
        if options.rate <= 0:
            raise BagError(f'Invalid rate {options.rate}: must be positive')
        self.options = options
        self._log = log or (lambda text: None)
        self.contents: BagContents = load_bag(options.bag)
        files = data_files(Path(options.bag)) if Path(options.bag).is_dir() else [options.bag]
        if not files:
            raise BagError(f"No data file in '{options.bag}'")
        self._file = Path(files[0])
        self._context: Any = None
        self._node: Any = None
        self._publishers: dict[str, Any] = {}
        self._clock_pub: Any = None
        self.published = 0
        # Bag time now playing (ns) and the wall time it was reached (monotonic ns).
        self._bag_now_ns = 0
        self._wall_ref_ns = 0
        self._playing = False

    def _start_node(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions
        from rclpy_zenoh import typesupport

        context = Context()
        rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
        self._context = context
        self._node = node = Node(
            'rosbag2_player', context=context, enable_rosout=False, start_parameter_services=False
        )
        wanted = set(self.options.topics)
        for topic in self.contents.topics:
            if wanted and topic.name not in wanted:
                continue
            try:
                msg_type = typesupport.message_class(topic.type)
            except Exception as err:  # a type this installation does not know
                self._log(f'[WARN] [rosbag2_player]: skipping {topic.name}: {err}')
                continue
            name = self.options.remaps.get(topic.name, topic.name)
            qos = qos_profile_from_dict(topic.offered_qos_profiles)
            self._publishers[topic.name] = node.create_publisher(msg_type, name, qos)
        if self.options.clock_hz > 0:
            from rosgraph_msgs.msg import Clock

            self._clock_pub = node.create_publisher(Clock, '/clock', 10)
        graph = context._graph()
        names = {self.options.remaps.get(t, t) for t in self._publishers}
        me = node.get_name()

        def ready() -> bool:
            seen = {p.name for n in names for p in graph.publishers(n) if p.node_name == me}
            return seen == names

        graph.wait_for(ready, DISCOVERY_WAIT_S)

    def _clock_loop(self, stop: threading.Event) -> None:
        from rosgraph_msgs.msg import Clock

        period = 1.0 / self.options.clock_hz
        msg = Clock()
        while not stop.wait(period):
            # As rosbag2's player: the clock is published from the start, paused at the bag's
            # first time until playback begins (so sim-time nodes and recorders, which wait for
            # a clock above zero, are running when the first message comes).
            now = self._bag_now_ns
            if self._playing:
                now += int((time.monotonic_ns() - self._wall_ref_ns) * self.options.rate)
            if now <= 0:
                continue
            msg.clock.sec, msg.clock.nanosec = divmod(now, 1_000_000_000)
            self._clock_pub.publish(msg)

    def _first_time_ns(self) -> int:
        """Log time of the first message to play (0 when the bag has none)."""
        from mcap.exceptions import McapError
        from mcap.reader import NonSeekingReader, make_reader

        topics = list(self._publishers)
        with self._file.open('rb') as stream:
            try:
                summary = make_reader(stream).get_summary()
            except McapError:
                summary = None
            if summary is not None and summary.statistics is not None:
                wanted = {c.id for c in summary.channels.values() if c.topic in topics}
                counts = summary.statistics.channel_message_counts
                if wanted and any(counts.get(cid, 0) for cid in wanted):
                    return int(summary.statistics.message_start_time)
            stream.seek(0)
            try:
                for _schema, channel, message in NonSeekingReader(stream).iter_messages():
                    if channel.topic in topics:
                        return int(message.log_time)
            except McapError:
                pass
        return 0

    def play(self, stop: threading.Event) -> int:
        """Publish the bag (looping with `loop`); returns the number of messages published."""
        from mcap.exceptions import McapError
        from mcap.reader import NonSeekingReader, make_reader

        self._start_node()
        clock_thread = None
        try:
            if self._clock_pub is not None:
                self._bag_now_ns, self._playing = self._first_time_ns(), False
                clock_thread = threading.Thread(target=self._clock_loop, args=(stop,), daemon=True)
                clock_thread.start()
            if self.options.delay_s > 0 and stop.wait(self.options.delay_s):
                return self.published
            topics = list(self._publishers)
            while not stop.is_set():
                with self._file.open('rb') as stream:
                    reader: Any = make_reader(stream)
                    in_order = True
                    try:
                        reader.get_summary()
                    except McapError:  # no summary (killed recording): read sequentially
                        stream.seek(0)
                        reader, in_order = NonSeekingReader(stream), False
                    try:
                        messages = reader.iter_messages(topics=topics, log_time_order=in_order)
                        self._play_once(messages, stop)
                    except McapError as err:  # a killed recording: play what is readable
                        self._log(
                            f'[WARN] [rosbag2_player]: {self._file} ends early '
                            f"({type(err).__name__}); run 'ros2 bag reindex' on it"
                        )
                if not self.options.loop:
                    break
        finally:
            if clock_thread is not None:
                # stopped before the clock is paused: a tick between the two would publish the
                # paused clock (the first message's time), a /clock jump back at the end
                stop.set()
                clock_thread.join(timeout=1.0)
            self._playing = False
            self.close()
        return self.published

    def _play_once(self, messages: Any, stop: threading.Event) -> None:
        rate = self.options.rate
        start_wall = None
        start_bag = 0
        for _schema, channel, message in messages:
            publisher = self._publishers.get(channel.topic)
            if publisher is None:
                continue
            stamp = message.log_time
            if start_wall is None:
                start_wall, start_bag = time.monotonic_ns(), stamp
                self._bag_now_ns, self._wall_ref_ns = stamp, start_wall
                self._playing = True
            target = start_wall + int((stamp - start_bag) / rate)
            delay_s = (target - time.monotonic_ns()) / 1e9
            if delay_s > 0 and stop.wait(delay_s):
                return
            if stop.is_set():
                return
            publisher.publish(message.data)
            self.published += 1

    def close(self) -> None:
        """Leave the graph."""
        node, self._node = self._node, None
        if node is not None:
            node.destroy_node()
        if self._context is not None:
            self._context.try_shutdown()
            self._context = None
