"""Write the derived channels into a recorded bag (what ``needle run`` does after a run).

Two passes over the bag's MCAP file, nothing but the derived channels changes:

1. rosbags' AnyReader deserializes the topics the scene and the errors are made of (truth,
   estimate, joint states, controller state, path, target, obstacles, probe pose) and
   :class:`~needle_bringup.foxglove.scene.SceneBuilder` turns them, tick by tick in stamp
   order, into ``/needle/tracking_error`` (every tick) and ``/needle/scene`` (every frame
   tick; every 50 ms of sim time without frames);
2. every recorded message is copied with its log time and bytes, in the file's order, into a new
   MCAP file (same schemas, channels with their QoS metadata, the ``rosbag2`` metadata record),
   with the derived messages merged in by log time and each image's JPEG copy on
   ``<topic>/compressed`` right after it. The new file replaces the old one atomically, then
   metadata.yaml gains the new topics (type, RIHS01 hash, counts).

Derived channels already in the bag are dropped and made again, so writing twice gives the
same bag. A bag without ground truth is left alone (nothing to derive).
"""

from __future__ import annotations

import heapq
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from needle_bringup.errors import NeedleBringupError
from needle_bringup.foxglove.scene import (
    DERIVED_CHANNELS,
    IMAGE_TOPICS,
    TOPIC_ERROR,
    TOPIC_SCENE,
    SceneBuilder,
    SceneStyle,
    compressed_message,
    compressed_topic,
)
from needle_bringup.foxglove.schemas import message_definition, type_hash, typestore

__all__ = ['DerivedSummary', 'SceneWriteError', 'derive_messages', 'scene_settings', 'write_scene']

SCENE_PERIOD_NS = 50_000_000  # scene cadence when the run has no image frames
JPEG_QUALITY = 90
# what the derived topics are recorded with (as rosbag2 records a reliable volatile topic)
_QOS = [
    {
        'history': 'keep_last',
        'depth': 10,
        'reliability': 'reliable',
        'durability': 'volatile',
        'deadline': {'sec': 9223372036, 'nsec': 854775807},
        'lifespan': {'sec': 9223372036, 'nsec': 854775807},
        'liveliness': 'automatic',
        'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
        'avoid_ros_namespace_conventions': False,
    }
]
_INPUTS = (
    '/needle/tip_pose/ground_truth',
    '/needle/tip_estimate',
    '/needle/joint_states',
    '/needle/controller/state',
    '/needle/desired_path',
    '/needle/target',
    '/needle/obstacles',
    '/ultrasound/probe_pose',
)


class SceneWriteError(NeedleBringupError, RuntimeError):
    """The bag cannot take the derived channels (not a bag, unreadable)."""


@dataclass
class DerivedSummary:
    """What was written: topic -> message count."""

    counts: dict[str, int] = field(default_factory=dict)


def _stamp(header: Any) -> int:
    from needle_plant.ticks import stamp_to_ns

    return stamp_to_ns(header.stamp.sec, header.stamp.nanosec)


def _xyz(p: Any) -> np.ndarray:
    return np.array([float(p.x), float(p.y), float(p.z)])


def scene_settings(bag: Path) -> tuple[SceneStyle, float]:
    """(style, pixel spacing [m]) from the run's stored scenario (defaults without one)."""
    from needle_bringup.analysis import read_scenario_block

    doc = read_scenario_block(bag) or {}
    spacing = 0.15e-3  # needle_tracker.geometry.ImageGeometry's default
    for section in ('needle_imager', '/**'):
        params = (doc.get(section) or {}).get('ros__parameters') or {}
        if 'pixel_spacing_m' in params:
            spacing = float(params['pixel_spacing_m'])
            break
    return SceneStyle(), spacing


def controller_mode(data: bytes) -> tuple[int, float]:
    """(stamp [ns], 'mode') of a serialized diagnostic_msgs/DiagnosticArray of the controller,
    read in place (one per tick; NaN when the law has no mode).

    Raises:
        needle_plant.codecs.MessageError: malformed bytes.
    """
    import struct

    from needle_plant import codecs

    order, stamp, offset = codecs.cdr_header(data)
    try:
        offset = 4 + ((offset - 4 + 3) & ~3)
        (n_status,) = struct.unpack_from(order + 'I', data, offset)
        offset += 4
        for _ in range(n_status):
            offset += 1  # level (octet)
            name, offset = codecs.cdr_string(data, order, offset)
            _message, offset = codecs.cdr_string(data, order, offset)
            _hardware_id, offset = codecs.cdr_string(data, order, offset)
            offset = 4 + ((offset - 4 + 3) & ~3)
            (n_values,) = struct.unpack_from(order + 'I', data, offset)
            offset += 4
            for _ in range(n_values):
                key, offset = codecs.cdr_string(data, order, offset)
                value, offset = codecs.cdr_string(data, order, offset)
                if name == b'needle_controller' and key == b'mode':
                    return stamp, float(value)
    except (struct.error, ValueError) as err:
        raise codecs.MessageError(f'controller state CDR: {err}') from None
    return stamp, math.nan


def derive_messages(bag: Path) -> list[tuple[int, str, bytes]]:
    """(log time [ns], topic, CDR bytes) of /needle/scene and /needle/tracking_error, sorted by
    time (ticks in stamp order; per stamp the first valid message, read by the nodes' own rules,
    needle_plant.codecs, as needle analyze reads them). Empty when the bag has no ground truth."""
    from rosbags.highlevel import AnyReader

    from needle_plant import codecs

    style, spacing = scene_settings(bag)
    per_topic: dict[str, dict[int, Any]] = {t: {} for t in _INPUTS}
    latched: dict[str, list[tuple[int, Any]]] = {t: [] for t in _INPUTS}
    image_size: tuple[int, int] | None = None
    with AnyReader([bag], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic in _INPUTS]
        for conn, log_ns, raw in reader.messages(connections=conns):
            try:
                if conn.topic == '/needle/tip_pose/ground_truth':  # every tick: read in place
                    stamp, p, R = codecs.cdr_pose_stamped(bytes(raw))
                    per_topic[conn.topic].setdefault(stamp, (p, R))
                    continue
                if conn.topic == '/needle/controller/state':  # every tick: the mode only
                    stamp, mode = controller_mode(bytes(raw))
                    per_topic[conn.topic].setdefault(stamp, mode)
                    continue
                msg: Any = reader.deserialize(raw, conn.msgtype)  # a generated message class
                header = getattr(msg, 'header', None)
                stamp = _stamp(header) if header is not None else int(log_ns)
                if conn.topic == '/needle/tip_estimate':
                    msg = codecs.estimate(msg)[0]
                elif conn.topic == '/needle/joint_states':
                    msg = codecs.joint_state(msg)
                elif conn.topic == '/ultrasound/probe_pose':
                    o = msg.pose.orientation
                    msg = (_xyz(msg.pose.position), (o.x, o.y, o.z, o.w))
            except Exception:
                continue
            if conn.topic in ('/needle/desired_path', '/needle/target', '/needle/obstacles'):
                latched[conn.topic].append((stamp, msg))
            else:
                per_topic[conn.topic].setdefault(stamp, msg)
        images = [c for c in reader.connections if c.topic == IMAGE_TOPICS[0]]
        for conn, _log_ns, raw in reader.messages(connections=images):
            msg = reader.deserialize(raw, conn.msgtype)
            image_size = (int(msg.width), int(msg.height))
            break
    truth = per_topic['/needle/tip_pose/ground_truth']
    if not truth:
        return []
    builder = SceneBuilder(style)
    if image_size is not None:
        builder.on_image_size(*image_size, spacing)
    paths = sorted(latched['/needle/desired_path'], key=lambda item: item[0])
    if paths:
        builder.on_path(*_path_samples(paths[0][1]))
    obstacles = latched['/needle/obstacles']
    if obstacles:
        builder.on_obstacles(_spheres(obstacles[-1][1]))
    targets = sorted(latched['/needle/target'], key=lambda item: item[0])
    probes = per_topic['/ultrasound/probe_pose']
    frame_stamps = set(probes)
    target_i = -1
    out: list[tuple[int, str, bytes]] = []
    serialize = builder.serialize
    for stamp in sorted(truth):
        builder.on_tip(stamp, *truth[stamp])
        while target_i + 1 < len(targets) and targets[target_i + 1][0] <= stamp:
            target_i += 1
        if targets:  # a latched target stamped after the first tick: the target all along
            builder.on_target(_xyz(targets[max(target_i, 0)][1].point))
        est = per_topic['/needle/tip_estimate'].get(stamp)
        if est is not None:
            builder.on_estimate(est)
        js = per_topic['/needle/joint_states'].get(stamp)
        if js is not None:
            builder.on_rotation(float(js[1]))  # (insertion, rotation, rates): the base angle
        tick_mode = per_topic['/needle/controller/state'].get(stamp)
        if tick_mode is not None:
            builder.on_controller(tick_mode)
        probe = probes.get(stamp)
        if probe is not None:
            builder.on_probe(*probe)
        error = builder.tracking_error(stamp)
        if error is not None:
            out.append((stamp, TOPIC_ERROR, serialize(error, DERIVED_CHANNELS[TOPIC_ERROR])))
        if stamp in frame_stamps or (not frame_stamps and stamp % SCENE_PERIOD_NS == 0):
            scene = builder.scene_update(stamp)
            out.append((stamp, TOPIC_SCENE, serialize(scene, DERIVED_CHANNELS[TOPIC_SCENE])))
    out.sort(key=lambda item: item[0])
    return out


def _path_samples(msg: Any) -> tuple[np.ndarray, np.ndarray | None]:
    points = np.array([_xyz(p.pose.position) for p in msg.poses]).reshape(-1, 3)
    stamps = np.array([_stamp(p.header) * 1e-9 for p in msg.poses])
    # depth-parametrised paths carry zero stamps; time-parametrised ones the path time
    return points, (stamps if np.any(stamps != 0.0) else None)


def _spheres(msg: Any) -> list[tuple[np.ndarray, float]]:
    out = []
    for m in msg.markers:
        if int(m.action) == 0:  # ADD / MODIFY
            out.append((_xyz(m.pose.position), float(m.scale.x)))
    return out


# ------------------------------------------------------------------------------ rewriting


def _data_file(bag: Path) -> Path:
    files = sorted(bag.glob('*.mcap'))
    if len(files) != 1:
        raise SceneWriteError(f"bag '{bag}' has {len(files)} .mcap files; expected one")
    return files[0]


def _recorded(stream: Any, channels: dict[int, Any]) -> Iterator[tuple[None, Any, Any]]:
    """(None, channel, message) of every message record in file order, streamed (the mcap
    library's StreamReader: bounded memory, unlike iter_messages on a large file)."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    for record in StreamReader(stream, skip_magic=False, emit_chunks=False).records:
        if isinstance(record, Message):
            yield None, channels[record.channel_id], record


def _merge(
    originals: Iterator[tuple[Any, Any, Any]], derived: list[tuple[int, str, bytes]]
) -> Iterator[tuple[int, Any, tuple[Any, Any, Any] | tuple[str, bytes]]]:
    """Originals (file order) and derived messages (time order), each derived message before
    the first original that is not older."""
    tagged_orig = ((m.log_time, 1, i, ('orig', (s, c, m))) for i, (s, c, m) in enumerate(originals))
    tagged_der = ((t, 0, i, ('der', (topic, data))) for i, (t, topic, data) in enumerate(derived))
    for t, _prio, _i, item in heapq.merge(tagged_der, tagged_orig):
        yield t, item[0], item[1]


def write_scene(bag: str | Path, *, jpeg_quality: int = JPEG_QUALITY) -> DerivedSummary:
    """Add the derived channels to a bag folder (see the module docstring).

    Raises:
        SceneWriteError: not a bag folder with one MCAP file and metadata.yaml.
    """
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, IndexType, Writer

    bag = Path(bag)
    meta_path = bag / 'metadata.yaml'
    if not meta_path.is_file():
        raise SceneWriteError(f"'{bag}' has no metadata.yaml (not a finished rosbag2 bag)")
    src = _data_file(bag)
    derived = derive_messages(bag)
    if not derived:
        return DerivedSummary()
    tmp = src.with_name(f'.{src.name}.scene.tmp')
    try:
        with src.open('rb') as fin, tmp.open('wb') as fout:
            reader = make_reader(fin)
            header = reader.get_header()
            summary = reader.get_summary()
            if summary is None:
                raise SceneWriteError(f"'{src}' has no MCAP summary (not a finished recording)")
            writer = Writer(
                fout,
                compression=_chunk_compression(summary.chunk_indexes, CompressionType),
                index_types=IndexType.ALL,
            )
            writer.start(profile=header.profile, library=header.library)
            schema_ids: dict[int, int] = {}
            channel_ids: dict[int, int] = {}
            for sid, schema in sorted(summary.schemas.items()):
                schema_ids[sid] = writer.register_schema(schema.name, schema.encoding, schema.data)
            for cid, channel in sorted(summary.channels.items()):
                if channel.topic in DERIVED_CHANNELS:
                    continue
                channel_ids[cid] = writer.register_channel(
                    channel.topic,
                    channel.message_encoding,
                    schema_ids.get(channel.schema_id, 0),
                    dict(channel.metadata),
                )
            qos_text = yaml.safe_dump(_QOS, sort_keys=False).strip()
            new_ids: dict[str, int] = {}
            for topic, type_name in DERIVED_CHANNELS.items():
                sid = writer.register_schema(
                    type_name, 'ros2msg', message_definition(type_name).encode()
                )
                new_ids[topic] = writer.register_channel(
                    topic, 'cdr', sid, {'offered_qos_profiles': qos_text}
                )
            with src.open('rb') as stream:
                merged = _merge(_recorded(stream, summary.channels), derived)
                counts = _copy(writer, merged, channel_ids, new_ids, jpeg_quality)
            for rec in reader.iter_metadata():
                data = dict(rec.metadata)
                if rec.name == 'rosbag2' and 'serialized_metadata' in data:
                    data['serialized_metadata'] = _patched_metadata_text(
                        data['serialized_metadata'], counts
                    )
                writer.add_metadata(rec.name, data)
            for att in reader.iter_attachments():
                writer.add_attachment(
                    att.create_time, att.log_time, att.name, att.media_type, att.data
                )
            writer.finish()
        os.replace(tmp, src)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    document = yaml.safe_load(meta_path.read_text('utf8'))
    info = document['rosbag2_bagfile_information']
    _patch_info(info, counts)
    meta_tmp = meta_path.with_name('.metadata.yaml.scene.tmp')
    meta_tmp.write_text(yaml.safe_dump(document, sort_keys=False), 'utf8')
    os.replace(meta_tmp, meta_path)
    return DerivedSummary(counts=counts)


def _copy(
    writer: Any,
    merged: Iterator[tuple[int, Any, Any]],
    channel_ids: dict[int, int],
    new_ids: dict[str, int],
    jpeg_quality: int,
) -> dict[str, int]:
    """Write the merged stream; each image is followed by its JPEG copy. Returns the derived
    counts per topic."""
    store = typestore()
    counts: dict[str, int] = {}
    for log_ns, kind, item in merged:
        if kind == 'der':
            topic, data = item
            writer.add_message(new_ids[topic], log_ns, data, log_ns)
            counts[topic] = counts.get(topic, 0) + 1
            continue
        _schema, channel, message = item
        out_id = channel_ids.get(channel.id)
        if out_id is None:
            continue  # an old derived channel: made again
        writer.add_message(
            out_id, message.log_time, message.data, message.publish_time, message.sequence
        )
        if channel.topic in IMAGE_TOPICS:
            try:
                img = store.deserialize_cdr(message.data, 'sensor_msgs/msg/Image')
            except Exception:
                continue
            comp = compressed_message(img, jpeg_quality)
            if comp is not None:
                topic = compressed_topic(channel.topic)
                data = bytes(store.serialize_cdr(comp, DERIVED_CHANNELS[topic]))
                writer.add_message(new_ids[topic], message.log_time, data, message.log_time)
                counts[topic] = counts.get(topic, 0) + 1
    return counts


def _patch_info(info: dict[str, Any], counts: dict[str, int]) -> None:
    """Put the derived topics (with these counts) into a rosbag2_bagfile_information dict."""
    topics = [
        e
        for e in info.get('topics_with_message_count') or []
        if e['topic_metadata']['name'] not in DERIVED_CHANNELS
    ]
    old_total = sum(int(e['message_count']) for e in info.get('topics_with_message_count') or [])
    kept_total = sum(int(e['message_count']) for e in topics)
    for topic, type_name in DERIVED_CHANNELS.items():
        topics.append(
            {
                'message_count': int(counts.get(topic, 0)),
                'topic_metadata': {
                    'name': topic,
                    'offered_qos_profiles': _QOS,
                    'serialization_format': 'cdr',
                    'type': type_name,
                    'type_description_hash': type_hash(type_name),
                },
            }
        )
    info['topics_with_message_count'] = topics
    total = kept_total + sum(counts.values())
    delta = total - old_total
    info['message_count'] = int(info.get('message_count', old_total)) + delta
    for entry in info.get('files') or []:
        entry['message_count'] = int(entry.get('message_count', old_total)) + delta


def _patched_metadata_text(text: str, counts: dict[str, int]) -> str:
    info = yaml.safe_load(text)
    if not isinstance(info, dict):
        return text
    _patch_info(info, counts)
    return yaml.safe_dump(info, sort_keys=False).strip()


def _chunk_compression(chunk_indexes: Any, kinds: Any) -> Any:
    """The mcap writer's CompressionType for the rewrite: the source's chunk codec (the
    recorder's zstd stays zstd), none when the source's chunks are uncompressed."""
    codecs = {index.compression for index in chunk_indexes}
    if 'zstd' in codecs:
        return kinds.ZSTD
    if 'lz4' in codecs:
        return kinds.LZ4
    return kinds.NONE
