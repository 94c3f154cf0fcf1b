"""The bag recorder: raw subscriptions streamed into a rosbag2 v9 MCAP bag.

Samples are taken on Zenoh's callback thread as received (serialized CDR bytes, no
deserialization) with their receive time (or the latest /clock time with use_sim_time) and
queued; the recording thread writes them with rosbags' Writer. As rosbag2 Jazzy's recorder:
with use_sim_time nothing is subscribed until /clock has shown a time above zero (rcl's
"clock started"), and a QoS override file (``--qos-profile-overrides-path``) sets the history,
depth, reliability and durability each topic is subscribed with. Every ``flush_period_s`` the
pending MCAP chunk is closed and the file flushed, so a killed recorder loses at most that
much data (recover with `ros2 bag reindex`), and memory does not grow with the recording.
Chunks are compressed as the options' :class:`~rclpy_zenoh.bag.storage.WriterOptions` say
(rosbag2's MCAP storage presets and storage config file).
"""

from __future__ import annotations

import contextlib
import errno
import os
import queue
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rclpy_zenoh.bag.errors import BagError, BagWriteError, OutputExistsError
from rclpy_zenoh.bag.metadata import default_ros_distro, qos_from_token
from rclpy_zenoh.bag.storage import WriterOptions, apply_writer_options, read_yaml_map

__all__ = [
    'Recorder',
    'RecorderOptions',
    'apply_qos_override',
    'default_output_name',
    'load_qos_overrides',
]

# Seconds between two closed-and-flushed chunks (upper bound of data lost on SIGKILL).
FLUSH_PERIOD_S = 0.5
# libyaml's C loader / dumper where PyYAML has it (the pure-Python ones take ~0.1 s a document
# on a loaded host, on the path from SIGINT to exit)
_YAML_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
_YAML_DUMPER = getattr(yaml, 'CSafeDumper', yaml.SafeDumper)
# CPython GIL switch interval while recording (see Recorder.run).
GIL_SWITCH_INTERVAL_S = 0.0005
# Seconds between two full graph rescans (graph changes also trigger one at once).
RESCAN_PERIOD_S = 1.0
# The writing loop wakes this often and writes everything queued meanwhile (bounds the
# reaction to a stop). Waking per sample costs a thread hand-off per message on every topic.
QUEUE_POLL_S = 0.01


def default_output_name() -> str:
    """rosbag2's default folder name: rosbag2_YYYY_MM_DD-HH_MM_SS (local time)."""
    return time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


def _hidden(name: str) -> bool:
    return any(part.startswith('_') for part in name.split('/') if part)


@dataclass
class RecorderOptions:
    """What to record: every topic (`all_topics`) or the listed ones."""

    output: Path
    topics: tuple[str, ...] = ()
    all_topics: bool = False
    use_sim_time: bool = False
    include_hidden_topics: bool = False
    exclude: tuple[str, ...] = ()
    flush_period_s: float = FLUSH_PERIOD_S
    qos_overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    writer: WriterOptions = field(default_factory=WriterOptions)


@dataclass
class _Recorded:
    connection: Any
    subscription: Any


class Recorder:
    """Records topics of the ROS graph into a new bag folder until :meth:`stop`.

    Usage: ``rec = Recorder(options); rec.open(); rec.run(stop_event); rec.close()``;
    :meth:`open` creates the folder (refusing an existing one), :meth:`close` writes the
    summary and metadata.yaml and is safe to call more than once.
    """

    def __init__(
        self, options: RecorderOptions, *, log: Callable[[str], None] | None = None
    ) -> None:
        self.options = options
        self._log = log or (lambda text: None)
        self._writer: Any = None
        self._queue: queue.SimpleQueue[tuple[Any, int, bytes]] = queue.SimpleQueue()
        self._recorded: dict[str, _Recorded] = {}
        self._warned: set[str] = set()
        self._graph_changed = threading.Event()
        self._context: Any = None
        self._node: Any = None
        self._sim_time_ns = 0
        self._clock_started = not options.use_sim_time
        self._closed = False
        self._failed: OSError | None = None
        self.written = 0

    # --- lifecycle ---------------------------------------------------------------------

    def open(self) -> None:
        """Create the bag folder and its MCAP data file.

        Raises:
            OutputExistsError: the output folder exists (rosbag2's message).
        """
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.rosbag2.errors import WriterError

        output = self.options.output
        if output.exists():
            raise OutputExistsError(f"Output folder '{output}' already exists.")
        writer = Writer(output, version=9, storage_plugin=StoragePlugin.MCAP)
        try:
            writer.open()
        except WriterError as err:
            raise OutputExistsError(f"Output folder '{output}' already exists.") from err
        writer.set_custom_data('recorder', 'rclpy_zenoh')
        _embed_distro(writer)
        apply_writer_options(writer.storage, self.options.writer)
        if self.options.writer.not_applied:
            self._log(
                '[WARN] [rosbag2_recorder]: MCAP writer options not applied by this recorder: '
                + ', '.join(self.options.writer.not_applied)
            )
        self._writer = writer

    def start_node(self, stop: threading.Event | None = None) -> bool:
        """Join the ROS graph (a private rclpy context, no signal handlers).

        Returns False when `stop` was set before the node was up: each phase (init, the node,
        its subscriptions) takes a second or more on a loaded host, so a stop is looked at
        between them instead of after all of them.
        """
        import rclpy
        from rclpy.context import Context
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        def stopped() -> bool:
            return stop is not None and stop.is_set()

        if stopped():
            return False
        context = Context()
        rclpy.init(args=[], context=context, signal_handler_options=SignalHandlerOptions.NO)
        self._context = context
        if stopped():
            return False
        self._node = Node(
            'rosbag2_recorder',
            context=context,
            enable_rosout=False,
            start_parameter_services=False,
        )
        if stopped():
            return False
        graph = context._graph()
        graph.add_listener(self._graph_changed.set)
        if self.options.use_sim_time:
            from rclpy.qos import QoSProfile
            from rosgraph_msgs.msg import Clock

            self._node._create_subscription_impl(
                Clock, '/clock', self._on_clock, QoSProfile(depth=10), direct=True
            )
            self._log(
                '[INFO] [rosbag2_recorder]: use_sim_time set, waiting for /clock before '
                'starting recording...'
            )
        return not stopped()

    def run(self, stop: threading.Event, duration_s: float | None = None) -> None:
        """Record until `stop` is set (or `duration_s` elapsed)."""
        writer = self._writer
        if writer is None:
            raise BagError('Recorder.run before open()')
        # The zenoh receive thread needs the GIL for every sample, while this thread writes.
        # With CPython's default 5 ms switch interval a busy writer can starve the receiver
        # long enough for the router to drop reliable keep-last samples (congestion DROP);
        # a shorter interval keeps the receiver's wait below a millisecond.
        sys.setswitchinterval(min(sys.getswitchinterval(), GIL_SWITCH_INTERVAL_S))
        flush_period = self.options.flush_period_s
        deadline = None if duration_s is None else time.monotonic() + duration_s
        next_flush = time.monotonic() + flush_period
        next_scan = 0.0
        while True:
            now = time.monotonic()
            if deadline is not None and now >= deadline:
                break
            if not self._clock_started and self._sim_time_ns > 0:
                self._clock_started = True
                self._log('[INFO] [rosbag2_recorder]: Sim time /clock found, starting recording.')
                self._graph_changed.set()
            if (
                self._node is not None
                and self._clock_started
                and (self._graph_changed.is_set() or now >= next_scan)
            ):
                self._graph_changed.clear()
                self._discover()
                next_scan = now + RESCAN_PERIOD_S
            try:
                for _ in range(100_000):  # what came since the last pass (bounded: stop is prompt)
                    try:
                        self._write(get_nowait(self._queue))
                    except queue.Empty:
                        break
                if time.monotonic() >= next_flush:
                    self.flush()
                    next_flush = time.monotonic() + flush_period
            except OSError as err:
                self._failed = err
                raise BagWriteError(self._write_error_text(err)) from None
            if stop.wait(QUEUE_POLL_S):
                break

    def close(self) -> None:
        """Stop receiving, write what is queued, close the MCAP file and write metadata.yaml."""
        if self._closed:
            return
        self._closed = True
        node, self._node = self._node, None
        if node is not None:
            for rec in self._recorded.values():
                node.destroy_subscription(rec.subscription)
        write_error = None
        while self._failed is None:
            try:
                self._write(self._queue.get_nowait())
            except queue.Empty:
                break
            except OSError as err:
                self._failed = err
                write_error = BagWriteError(self._write_error_text(err))
        writer, self._writer = self._writer, None
        if writer is not None:
            if self._failed is not None:
                # the file cannot take the summary: leave what was flushed, for a reindex
                with contextlib.suppress(Exception):
                    writer.abort()
            else:
                try:
                    writer.close()
                    self._patch_metadata(writer.path)
                except OSError as err:
                    self._failed = err
                    write_error = BagWriteError(self._write_error_text(err))
                    with contextlib.suppress(Exception):
                        writer.abort()
        if node is not None:
            node.destroy_node()
        if self._context is not None:
            self._context.try_shutdown()
            self._context = None
        if write_error is not None:
            raise write_error

    # --- data ----------------------------------------------------------------------------

    def _write_error_text(self, err: OSError) -> str:
        code = errno.errorcode.get(err.errno or 0, str(err.errno))
        path = self.options.output
        size = sum(f.stat().st_size for f in path.glob('*.mcap')) if path.is_dir() else 0
        return (
            f'cannot write the bag {str(path)!r}: {err.strerror or err} ({code}) after '
            f'{self.written} messages, {size} bytes on disk; what was flushed before is '
            f"readable after 'ros2 bag reindex {path}'"
        )

    def _write(self, item: tuple[Any, int, bytes]) -> None:
        connection, stamp_ns, data = item
        self._writer.write(connection, stamp_ns, data)
        self.written += 1

    def flush(self) -> None:
        """Close the pending MCAP chunk (if it holds messages) and flush the file to the OS."""
        writer = self._writer
        storage = getattr(writer, 'storage', None)
        if storage is None:
            return
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()

    def _on_clock(self, msg: Any) -> None:
        self._sim_time_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def _callback(self, connection: Any) -> Callable[[bytes, dict[str, Any]], None]:
        put = self._queue.put
        if self.options.use_sim_time:

            def on_sim(data: bytes, info: dict[str, Any]) -> None:
                put((connection, self._sim_time_ns, data))

            return on_sim

        def on_sample(data: bytes, info: dict[str, Any]) -> None:
            put((connection, info['received_timestamp'], data))

        return on_sample

    # --- discovery ---------------------------------------------------------------------

    def _wanted(self, topic: str) -> bool:
        opts = self.options
        if topic in opts.exclude:
            return False
        if opts.all_topics:
            return opts.include_hidden_topics or not _hidden(topic)
        return topic in opts.topics

    def _discover(self) -> None:
        node = self._node
        graph = self._context._graph()
        for topic, types in graph.topic_names_and_types():
            if topic in self._recorded or not self._wanted(topic):
                continue
            publishers = [p for p in graph.publishers(topic) if p.node_name != node.get_name()]
            if not publishers:
                continue
            if len(types) > 1 and topic not in self._warned:
                self._warned.add(topic)
                self._log(
                    f'[WARN] [rosbag2_recorder]: topic {topic} has several types {types}; '
                    f'recording {publishers[0].type_name}'
                )
            self._subscribe(topic, publishers[0].type_name, publishers)

    def _subscribe(self, topic: str, type_name: str, publishers: list[Any]) -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy_zenoh import typesupport

        try:
            msg_type = typesupport.message_class(type_name)
            msgdef, _ = typesupport.message_definition(type_name)
            type_hash = typesupport.type_hash(type_name)
        except Exception as err:  # a type this installation does not know
            if topic not in self._warned:
                self._warned.add(topic)
                self._log(
                    f'[ERROR] [rosbag2_recorder]: cannot record {topic}: unknown type '
                    f'{type_name} ({err})'
                )
            return
        offers = [p for p in publishers if p.type_name == type_name]
        foreign = sorted({p.type_hash for p in offers if p.type_hash != type_hash})
        if foreign:  # another type version: its samples use another key and cannot arrive
            self._log(
                f'[WARN] [rosbag2_recorder]: {topic}: publishers offer {type_name} with type '
                f'hash {", ".join(foreign)}, this installation has {type_hash}'
            )
        latched = any(p.qos['durability'] == 1 for p in offers)
        reliable = all(p.qos['reliability'] != 2 for p in offers)
        depth = max([int(p.qos['depth']) for p in offers] + [10])
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        )
        override = self.options.qos_overrides.get(topic)
        if override:
            qos = apply_qos_override(qos, override)
        connection = self._writer.add_connection(
            topic,
            type_name,
            msgdef=msgdef,
            rihs01=type_hash,
            serialization_format='cdr',
            offered_qos_profiles=[qos_from_token(p.qos) for p in offers],
        )
        subscription = self._node._create_subscription_impl(
            msg_type, topic, self._callback(connection), qos, raw=True, direct=True
        )
        self._recorded[topic] = _Recorded(connection, subscription)
        self._log(f"[INFO] [rosbag2_recorder]: Subscribed to topic '{topic}'")

    # --- metadata ----------------------------------------------------------------------

    def _patch_metadata(self, bag_dir: Path) -> None:
        """rosbags writes ros_distro 'rosbags': record the distro (as rosbag2 does)."""
        path = Path(bag_dir) / 'metadata.yaml'
        document = yaml.load(path.read_text('utf8'), Loader=_YAML_LOADER)
        info = document['rosbag2_bagfile_information']
        info['ros_distro'] = default_ros_distro()
        for entry in info.get('topics_with_message_count') or []:
            meta = entry['topic_metadata']
            if not isinstance(meta.get('offered_qos_profiles'), list):
                meta['offered_qos_profiles'] = []
        tmp = path.with_suffix('.yaml.tmp')
        tmp.write_text(yaml.dump(document, Dumper=_YAML_DUMPER, sort_keys=False), 'utf8')
        os.replace(tmp, path)

    @property
    def topics(self) -> list[str]:
        """Topics subscribed so far."""
        return sorted(self._recorded)


def _embed_distro(writer: Any) -> None:
    """rosbags embeds its metadata copy in the MCAP with ros_distro 'rosbags'; name the distro.

    `ros2 bag info` of a real ROS 2 reads that copy (the MCAP 'rosbag2' metadata record), so
    it must say what metadata.yaml says.
    """
    storage = writer.storage
    close = storage.close

    def close_with_distro(version: int, metadata: str) -> None:
        info = yaml.load(metadata, Loader=_YAML_LOADER)
        if isinstance(info, dict):
            info['ros_distro'] = default_ros_distro()
            metadata = yaml.dump(info, Dumper=_YAML_DUMPER, sort_keys=False).strip()
        close(version, metadata)

    storage.close = close_with_distro


_QOS_KEYS = {
    'history': {'keep_last': 'KEEP_LAST', 'keep_all': 'KEEP_ALL', 'system_default': None},
    'reliability': {
        'reliable': 'RELIABLE',
        'best_effort': 'BEST_EFFORT',
        'system_default': None,
    },
    'durability': {
        'volatile': 'VOLATILE',
        'transient_local': 'TRANSIENT_LOCAL',
        'system_default': None,
    },
}
# Keys of rosbag2's override format that this recorder accepts and does not apply (they do not
# change what is recorded).
_QOS_IGNORED = (
    'deadline',
    'lifespan',
    'liveliness',
    'liveliness_lease_duration',
    'avoid_ros_namespace_conventions',
)


def load_qos_overrides(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a rosbag2 QoS override file: ``{topic: {history, depth, reliability, durability}}``.

    Raises:
        BagError: unreadable file, or a value outside rosbag2's choices (named with its topic).
    """
    document = read_yaml_map(path, 'QoS override file', 'topics')
    out: dict[str, dict[str, Any]] = {}
    for topic, profile in document.items():
        if not isinstance(profile, dict):
            raise BagError(f'QoS override for {topic!r}: expected a map, got {profile!r}')
        checked: dict[str, Any] = {}
        for key, value in profile.items():
            if key in _QOS_KEYS:
                choices = _QOS_KEYS[key]
                if str(value).lower() not in choices:
                    raise BagError(
                        f'QoS override for {topic!r}: {key} must be one of '
                        f'{", ".join(choices)}, got {value!r}'
                    )
                checked[key] = str(value).lower()
            elif key == 'depth':
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    raise BagError(
                        f'QoS override for {topic!r}: depth must be an integer >= 0, got {value!r}'
                    )
                checked[key] = value
            elif key not in _QOS_IGNORED:
                raise BagError(
                    f'QoS override for {topic!r}: unknown key {key!r} (known: history, depth, '
                    f'reliability, durability, {", ".join(_QOS_IGNORED)})'
                )
        out['/' + str(topic).lstrip('/')] = checked
    return out


def apply_qos_override(qos: Any, override: dict[str, Any]) -> Any:
    """A copy of the QoSProfile `qos` with the override's history, depth, reliability and
    durability."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    values = {
        'history': qos.history,
        'depth': qos.depth,
        'reliability': qos.reliability,
        'durability': qos.durability,
    }
    enums = {
        'history': HistoryPolicy,
        'reliability': ReliabilityPolicy,
        'durability': DurabilityPolicy,
    }
    for key, enum in enums.items():
        name = _QOS_KEYS[key].get(override.get(key, 'system_default'))
        if name is not None:
            values[key] = enum[name]
    if 'depth' in override:
        values['depth'] = override['depth']
    return QoSProfile(**values)


def get_nowait(q: queue.SimpleQueue) -> Any:
    """SimpleQueue.get_nowait (a module function keeps the hot loop free of attribute lookups)."""
    return q.get_nowait()
