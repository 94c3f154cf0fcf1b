"""Summaries of MCAP data files and `ros2 bag reindex`: rebuild metadata.yaml (and the index).

A bag whose recorder was killed (SIGKILL, power loss) has a data file without summary section
and no metadata.yaml; the chunks written so far are intact because the recorder closes and
flushes a chunk at least every ``Recorder.flush_period_s``. :func:`reindex` scans such a file
sequentially (stopping at a truncated last record), rewrites it with a full index, and writes
metadata.yaml; a complete file is only summarized.
"""

from __future__ import annotations

import contextlib
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

from rclpy_zenoh.bag.errors import BagError, NotABagError
from rclpy_zenoh.bag.metadata import (
    STORAGE_ID,
    BagContents,
    TopicSummary,
    build_metadata,
    data_files,
    default_ros_distro,
    write_metadata,
)

__all__ = ['ScanResult', 'reindex', 'scan_mcap', 'summarize_mcap']

_UNKNOWN_HASH = 'RIHS01_' + '0' * 64
MCAP_MAGIC = b'\x89MCAP0\r\n'


@dataclass
class ScanResult:
    """Schemas, channels and per-channel counts/times of an MCAP file."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    complete: bool = True


def _type_hash(type_name: str) -> str:
    from rclpy_zenoh import typesupport

    try:
        return typesupport.type_hash(type_name)
    except Exception:  # a type unknown to our typestore: keep the bag usable
        return _UNKNOWN_HASH


def _channel_qos(channel: Channel) -> list[dict[str, Any]]:
    text = channel.metadata.get('offered_qos_profiles', '')
    try:
        value = yaml.safe_load(text) if text.strip() else []
    except yaml.YAMLError:
        return []
    return value if isinstance(value, list) else []


def _iter_tolerant(path: Path) -> Any:
    """Records of a possibly truncated MCAP file; the generator ends at the first bad record."""
    with path.open('rb') as stream:
        reader = StreamReader(stream, skip_magic=False)
        iterator = reader.records
        while True:
            try:
                record = next(iterator)
            except StopIteration:
                return
            except Exception:  # truncated or half-written record at the end of a killed recording
                yield None
                return
            yield record


def scan_mcap(path: Path) -> ScanResult:
    """Scan an MCAP file record by record (works without a summary section)."""
    result = ScanResult()
    start, end = 2**63 - 1, 0
    for record in _iter_tolerant(path):
        if record is None:
            result.complete = False
            break
        if isinstance(record, Schema):
            result.schemas[record.id] = record
        elif isinstance(record, Channel):
            result.channels[record.id] = record
            result.counts.setdefault(record.id, 0)
        elif isinstance(record, Message):
            result.counts[record.channel_id] = result.counts.get(record.channel_id, 0) + 1
            start = min(start, record.log_time)
            end = max(end, record.log_time)
    else:
        result.complete = True
    if end:
        result.start_ns, result.end_ns = start, end
    return result


def _read_summary(path: Path) -> ScanResult | None:
    """The file's summary section (None when the file has none or it does not parse)."""
    try:
        with path.open('rb') as stream:
            summary = make_reader(stream).get_summary()
    except Exception:  # no footer: a killed recording
        return None
    if summary is None or summary.statistics is None:
        return None
    stats = summary.statistics
    result = ScanResult(schemas=dict(summary.schemas), channels=dict(summary.channels))
    result.counts = {cid: stats.channel_message_counts.get(cid, 0) for cid in result.channels}
    if stats.message_count:
        result.start_ns, result.end_ns = stats.message_start_time, stats.message_end_time
    return result


def _topics(result: ScanResult) -> list[TopicSummary]:
    topics = []
    for cid, channel in sorted(result.channels.items()):
        schema = result.schemas.get(channel.schema_id)
        type_name = schema.name if schema is not None else ''
        topics.append(
            TopicSummary(
                name=channel.topic,
                type=type_name,
                type_description_hash=_type_hash(type_name),
                offered_qos_profiles=_channel_qos(channel),
                message_count=result.counts.get(cid, 0),
                serialization_format=channel.message_encoding,
            )
        )
    return topics


def _chunk_compression(path: Path) -> str:
    """The compression of the file's first chunk record ('' for none or no chunk)."""
    with path.open('rb') as stream:
        stream.seek(len(MCAP_MAGIC))
        while True:
            head = stream.read(9)
            if len(head) < 9:
                return ''
            opcode, length = head[0], int.from_bytes(head[1:], 'little')
            if opcode != 0x06:  # not a Chunk record (MCAP spec): skip it
                stream.seek(length, 1)
                continue
            fixed = stream.read(8 + 8 + 8 + 4 + 4)  # start, end, uncompressed size, crc, strlen
            if len(fixed) < 32:
                return ''
            size = int.from_bytes(fixed[28:32], 'little')
            return stream.read(size).decode('utf8', 'replace')


def _check_magic(path: Path) -> None:
    with path.open('rb') as stream:
        if stream.read(8) != MCAP_MAGIC:
            raise BagError(f"'{path}' is not an MCAP file (bad magic)")


def summarize_mcap(path: Path) -> BagContents:
    """BagContents of one MCAP file: from its summary, or a sequential scan without one.

    Raises:
        BagError: the file does not start with the MCAP magic.
    """
    path = Path(path)
    _check_magic(path)
    result = _read_summary(path) or scan_mcap(path)
    topics = _topics(result)
    return BagContents(
        path=path.parent,
        files=[path.name],
        storage_identifier=STORAGE_ID,
        ros_distro=default_ros_distro(),
        starting_time_ns=result.start_ns,
        duration_ns=max(0, result.end_ns - result.start_ns),
        message_count=sum(t.message_count for t in topics),
        topics=topics,
        from_metadata=False,
    )


def _rewrite(path: Path, result: ScanResult) -> None:
    """Rewrite a truncated data file with rosbags' writer (full chunk index and summary), its
    chunks compressed with the codec of the original's.

    Streams: a second sequential pass copies the messages, so memory stays bounded.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.metadata import parse_qos

    from rclpy_zenoh.bag.storage import apply_writer_options, writer_options

    compression = {'zstd': 'Zstd', 'lz4': 'Lz4'}.get(_chunk_compression(path), 'None')
    tmp_dir = path.parent / f'.{path.stem}.reindex'
    if tmp_dir.exists():
        shutil.rmtree(tmp_dir)
    writer = Writer(tmp_dir, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    # compressed chunks stay compressed (at the default level: the original one is not stored)
    apply_writer_options(writer.storage, writer_options('none', {'compression': compression}))
    try:
        connections = {}
        for cid, channel in sorted(result.channels.items()):
            schema = result.schemas.get(channel.schema_id)
            if schema is None:
                continue
            connections[cid] = writer.add_connection(
                channel.topic,
                schema.name,
                msgdef=schema.data.decode('utf8'),
                rihs01=_type_hash(schema.name),
                serialization_format=channel.message_encoding,
                offered_qos_profiles=parse_qos(_channel_qos(channel)),
            )
        for record in _iter_tolerant(path):
            if isinstance(record, Message):
                conn = connections.get(record.channel_id)
                if conn is not None:
                    writer.write(conn, record.log_time, record.data)
        writer.close()
    except BaseException:
        writer.abort()
        shutil.rmtree(tmp_dir, ignore_errors=True)
        raise
    (tmp_dir / f'{tmp_dir.name}.mcap').replace(path)
    shutil.rmtree(tmp_dir, ignore_errors=True)


def reindex(bag_dir: str | Path) -> BagContents:
    """Rebuild metadata.yaml of a bag folder from its data file (re-indexing a truncated file).

    Raises:
        NotABagError: the folder has no .mcap data file.
        BagError: the data file has no valid MCAP header.
    """
    bag_dir = Path(bag_dir)
    files = data_files(bag_dir) if bag_dir.is_dir() else []
    if not files:
        raise NotABagError(
            f"No storage could be initialized from the inputs: '{bag_dir}' has no .mcap data file"
        )
    path = files[0]
    _check_magic(path)
    result = _read_summary(path)
    if result is None:
        result = scan_mcap(path)
        _rewrite(path, result)
    topics = _topics(result)
    document = build_metadata(
        path.name, topics, result.start_ns, max(0, result.end_ns - result.start_ns)
    )
    with contextlib.suppress(FileNotFoundError):
        (bag_dir / 'metadata.yaml.tmp').unlink()
    write_metadata(bag_dir, document)
    return summarize_mcap(path)
