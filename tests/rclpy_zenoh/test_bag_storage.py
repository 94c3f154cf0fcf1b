"""MCAP writer options (rosbag2's storage presets and storage config file), graph-free.

Bags are written with rosbags' writer and the options applied, then read back by two readers
that are not ours (the `mcap` library and rosbags' AnyReader): same messages, same counts,
chunks compressed with the codec asked for and closed at the chunk size asked for.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from rclpy_zenoh import typesupport
from rclpy_zenoh.bag.errors import BagError
from rclpy_zenoh.bag.metadata import qos_from_token
from rclpy_zenoh.bag.storage import (
    WriterOptions,
    apply_writer_options,
    load_storage_config,
    writer_options,
)
from rclpy_zenoh.wire import parse_qos_chunk

N = 300


def write_bag(path: Path, options: WriterOptions) -> list[bytes]:
    """N String + N 64x64 mono8 Image messages (4-bit noise, each row twice: the matches are
    found at every zstd level, the noise only entropy-codes at levels > 0); returns the
    serialized images in order."""
    string_cls = typesupport.message_class('std_msgs/msg/String')
    image_cls = typesupport.message_class('sensor_msgs/msg/Image')
    qos = [qos_from_token(parse_qos_chunk('::,10:,:,:,,'))]
    rng = np.random.default_rng(0)
    images = []
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        apply_writer_options(writer.storage, options)
        conns = {}
        for topic, name in (('/s', 'std_msgs/msg/String'), ('/i', 'sensor_msgs/msg/Image')):
            conns[topic] = writer.add_connection(
                topic,
                name,
                msgdef=typesupport.message_definition(name)[0],
                rihs01=typesupport.type_hash(name),
                offered_qos_profiles=qos,
            )
        for i in range(N):
            t = 1_700_000_000_000_000_000 + i * 1_000_000
            writer.write(conns['/s'], t, typesupport.serialize(string_cls(data=f'm{i} ' * 20)))
            pixels = np.repeat(rng.integers(0, 16, (32, 64), dtype=np.uint8) * 16, 2, axis=0)
            pixels = pixels.tobytes()
            image = image_cls(height=64, width=64, encoding='mono8', step=64, data=pixels)
            images.append(typesupport.serialize(image))
            writer.write(conns['/i'], t, images[-1])
    return images


def read_back(bag: Path, images: list[bytes]) -> list:
    """Check both readers see every message; return the mcap chunk indexes."""
    data = bag / f'{bag.name}.mcap'
    with data.open('rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        counts = summary.statistics.channel_message_counts
        by_topic = {c.topic: cid for cid, c in summary.channels.items()}
        assert counts[by_topic['/s']] == N and counts[by_topic['/i']] == N
        got = [m.data for _s, _c, m in reader.iter_messages(topics=['/i'])]
        assert got == images
        chunks = list(summary.chunk_indexes)
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == {'/s': N, '/i': N}
        strings = [
            reader.deserialize(raw, c.msgtype).data
            for c, _t, raw in reader.messages()
            if c.topic == '/s'
        ]
        assert strings == [f'm{i} ' * 20 for i in range(N)]
    return chunks


@pytest.mark.parametrize(
    ('preset', 'codec'),
    [('none', ''), ('fastwrite', ''), ('zstd_fast', 'zstd'), ('zstd_small', 'zstd')],
)
def test_presets_write_bags_both_readers_read(tmp_path: Path, preset: str, codec: str) -> None:
    options = writer_options(preset)
    images = write_bag(tmp_path / 'b', options)
    chunks = read_back(tmp_path / 'b', images)
    assert {c.compression for c in chunks} == {codec}
    if codec:  # half the rows repeat
        assert sum(c.compressed_size for c in chunks) < 0.8 * sum(
            c.uncompressed_size for c in chunks
        )
    else:
        assert all(c.compressed_size == c.uncompressed_size for c in chunks)
    assert options.not_applied == (('noChunking',) if preset == 'fastwrite' else ())


def test_zstd_small_is_smaller_than_zstd_fast(tmp_path: Path) -> None:
    sizes = {}
    for preset in ('none', 'zstd_fast', 'zstd_small'):
        write_bag(tmp_path / preset, writer_options(preset))
        sizes[preset] = (tmp_path / preset / f'{preset}.mcap').stat().st_size
    assert sizes['zstd_small'] < sizes['zstd_fast'] < sizes['none']


def test_config_file_overlays_preset_lz4_and_chunk_size(tmp_path: Path) -> None:
    config = tmp_path / 'mcap.yaml'
    config.write_text('compression: Lz4\ncompressionLevel: Fast\nchunkSize: 65536\n')
    options = writer_options('zstd_small', load_storage_config(config))
    assert (options.compression, options.codec_level, options.chunk_size) == ('lz4', 0, 65536)
    images = write_bag(tmp_path / 'b', options)
    chunks = read_back(tmp_path / 'b', images)
    assert {c.compression for c in chunks} == {'lz4'}
    # each chunk closes at the first record past 64 KiB (one image is 4 KiB + header)
    assert all(65536 <= c.uncompressed_size < 65536 + 5000 for c in chunks[:-1])
    assert len(chunks) > 10


def test_default_level_names_libmcap_levels() -> None:
    assert writer_options('zstd_fast').codec_level == -5
    assert writer_options('zstd_small').codec_level == 19
    assert writer_options('none', {'compression': 'Zstd'}).codec_level == 1
    assert writer_options('none').codec_level is None
    assert writer_options('none', {'compression': 'Zstd'}).describe() == (
        'zstd level 1 (Default), chunks of 768 KiB'
    )


@pytest.mark.parametrize(
    ('preset', 'config', 'match'),
    [
        ('zstd_medium', {}, "valid options are 'none', 'fastwrite'.*: zstd_medium"),
        ('none', {'compression': 'zstd'}, "compression must be one of None, Zstd, Lz4, got 'zstd'"),
        ('none', {'compressionLevel': 3}, 'compressionLevel must be one of Fastest.*got 3'),
        ('none', {'chunkSize': 0}, r'chunkSize must be an integer >= 1 \(bytes\), got 0'),
        ('none', {'chunkSize': True}, 'chunkSize must be an integer'),
        ('none', {'chunk_size': 10}, "unknown McapWriterOptions key 'chunk_size'"),
    ],
)
def test_bad_options_are_named(preset: str, config: dict, match: str) -> None:
    with pytest.raises(BagError, match=match):
        writer_options(preset, config)


def test_bad_config_files(tmp_path: Path) -> None:
    with pytest.raises(BagError, match='cannot read the storage config file'):
        load_storage_config(tmp_path / 'missing.yaml')
    listed = tmp_path / 'list.yaml'
    listed.write_text('- compression\n')
    with pytest.raises(BagError, match='expected a map of McapWriterOptions'):
        load_storage_config(listed)
    empty = tmp_path / 'empty.yaml'
    empty.write_text('')
    assert load_storage_config(empty) == {}


def test_not_applied_keys_are_reported() -> None:
    options = writer_options('none', {'noChunkCRC': True, 'noSummary': True, 'noChunking': True})
    assert options.not_applied == ('noSummary', 'noChunking')


def test_reindex_truncated_zstd_bag_stays_compressed(tmp_path: Path) -> None:
    from rclpy_zenoh.bag.reindex import reindex

    bag = tmp_path / 'cut'
    images = write_bag(bag, writer_options('none', {'compression': 'Zstd', 'chunkSize': 32768}))
    data = bag / 'cut.mcap'
    full = data.read_bytes()
    data.write_bytes(full[: len(full) * 2 // 3])  # a recorder killed mid-write
    (bag / 'metadata.yaml').unlink()
    recovered = reindex(bag)
    n = recovered.message_count // 2
    assert 0 < n < N
    with data.open('rb') as stream:
        summary = make_reader(stream).get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {'zstd'}
    with AnyReader([bag]) as reader:
        got = [raw for c, _t, raw in reader.messages() if c.topic == '/i']
    assert [bytes(g) for g in got] == images[: len(got)] and len(got) >= n - 1
