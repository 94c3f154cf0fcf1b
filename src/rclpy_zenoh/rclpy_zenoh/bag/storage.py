"""MCAP writer options as rosbag2's MCAP storage plugin (Jazzy) takes them.

rosbag2 configures its MCAP writer with ``--storage-preset-profile`` (``none``, ``fastwrite``,
``zstd_fast``, ``zstd_small``) and ``--storage-config-file`` (a YAML map of libmcap's
``McapWriterOptions``, overlaid on the preset). This module parses both into
:class:`WriterOptions` and applies them to a rosbags MCAP writer: chunk compression (zstd or
lz4, at libmcap's level for each ``compressionLevel`` name) and the chunk size. Readers need
nothing to know: the compression is named in every chunk record (MCAP spec), and the mcap
library, rosbags' readers, Foxglove and rosbag2 decompress it themselves.

rosbag2's plugin defaults are kept: no chunk compression, no chunk CRC. What rosbags' writer
cannot do is listed in :data:`NOT_APPLIED` (accepted, warned about, without effect): e.g.
``fastwrite`` asks for no chunking, and this writer always writes chunks.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import yaml

from rclpy_zenoh.bag.errors import BagError

__all__ = [
    'COMPRESSION_LEVELS',
    'NOT_APPLIED',
    'PRESET_PROFILES',
    'WriterOptions',
    'apply_writer_options',
    'load_storage_config',
    'writer_options',
]

#: (name, description) of rosbag2_storage_mcap's preset profiles, in its order (the first is
#: the default).
PRESET_PROFILES: tuple[tuple[str, str], ...] = (
    ('none', 'Default profile, no special settings.'),
    ('fastwrite', 'Disables CRC and chunking for faster writing.'),
    ('zstd_fast', 'Use Zstd chunk compression on Fastest level.'),
    ('zstd_small', 'Use Zstd chunk compression on Slowest level, for smallest file size.'),
)

#: libmcap's CompressionLevel names -> the codec's level (mcap/writer.inl, ZStdCompressionLevel
#: and LZ4CompressionLevel: zstd -5 / -3 / 1 / 5 / 19; lz4 frame -1 ("fast acceleration"), 0,
#: then LZ4HC levels 9 / 10 / 12)
COMPRESSION_LEVELS: dict[str, dict[str, int]] = {
    'zstd': {'Fastest': -5, 'Fast': -3, 'Default': 1, 'Slow': 5, 'Slowest': 19},
    'lz4': {'Fastest': -1, 'Fast': 0, 'Default': 9, 'Slow': 10, 'Slowest': 12},
}
_COMPRESSIONS = {'None': '', 'Zstd': 'zstd', 'Lz4': 'lz4'}
# libmcap's DefaultChunkSize (mcap/types.hpp); rosbags' writer closes a chunk past 1 MiB.
DEFAULT_CHUNK_SIZE = 768 * 1024
#: McapWriterOptions keys accepted and not applied: the CRC, summary and index switches (this
#: writer writes no CRCs and always writes the full summary and indexes) and noChunking.
NOT_APPLIED = (
    'noChunkCRC',
    'noAttachmentCRC',
    'enableDataCRC',
    'noSummaryCRC',
    'noChunking',
    'noMessageIndex',
    'noSummary',
    'forceCompression',
    'profile',
    'library',
    'noRepeatedSchemas',
    'noRepeatedChannels',
    'noAttachmentIndex',
    'noMetadataIndex',
    'noChunkIndex',
    'noStatistics',
    'noSummaryOffsets',
)


@dataclass(frozen=True)
class WriterOptions:
    """How MCAP chunks are written.

    Attributes:
        compression: '' (none), 'zstd' or 'lz4'.
        level: libmcap's compression level name ('Fastest' ... 'Slowest').
        chunk_size: bytes of uncompressed records after which a chunk is closed.
        not_applied: option keys given that this writer cannot honour (for a warning).
    """

    compression: str = ''
    level: str = 'Default'
    chunk_size: int = DEFAULT_CHUNK_SIZE
    not_applied: tuple[str, ...] = ()

    @property
    def codec_level(self) -> int | None:
        """The codec's own level number (None without compression)."""
        if not self.compression:
            return None
        return COMPRESSION_LEVELS[self.compression][self.level]

    def describe(self) -> str:
        """One line for logs, e.g. 'zstd level 1 (Default), chunks of 768 KiB'."""
        what = (
            f'{self.compression} level {self.codec_level} ({self.level})'
            if self.compression
            else 'no compression'
        )
        return f'{what}, chunks of {self.chunk_size // 1024} KiB'


def _preset(name: str) -> WriterOptions:
    """rosbag2_storage_mcap's SetOptionsForPreset (mcap_storage.cpp)."""
    if name == 'none':
        return WriterOptions()
    if name == 'fastwrite':
        return WriterOptions(not_applied=('noChunking',))
    if name == 'zstd_fast':
        return WriterOptions(compression='zstd', level='Fastest')
    if name == 'zstd_small':
        return WriterOptions(compression='zstd', level='Slowest', chunk_size=4 * 1024 * 1024)
    names = ', '.join(f"'{p}'" for p, _ in PRESET_PROFILES)
    raise BagError(f'unknown MCAP storage preset profile (valid options are {names}): {name}')


def load_storage_config(path: str | Path) -> dict[str, Any]:
    """Read a ``--storage-config-file``: a YAML map of McapWriterOptions keys.

    Raises:
        BagError: unreadable file, not a map, an unknown key or a value of the wrong kind.
    """
    return read_yaml_map(path, 'storage config file', 'McapWriterOptions')


def read_yaml_map(path: str | Path, what: str, of: str) -> dict[Any, Any]:
    """The YAML map in the rosbag2 option file `path` ({} for an empty file).

    Raises:
        BagError: unreadable file or not a map (named as `what`, expected a map of `of`).
    """
    try:
        document = yaml.safe_load(Path(path).read_text('utf8'))
    except (OSError, yaml.YAMLError) as err:
        raise BagError(f'cannot read the {what} {str(path)!r}: {err}') from None
    if document is None:
        return {}
    if not isinstance(document, dict):
        raise BagError(f'{what} {str(path)!r}: expected a map of {of}')
    return document


def writer_options(preset: str = 'none', config: dict[str, Any] | None = None) -> WriterOptions:
    """The preset's options with the storage config's keys overlaid (rosbag2's order).

    Raises:
        BagError: unknown preset or key; compression, compressionLevel or chunkSize out of
            their choices (the message names the value and the choices).
    """
    options = _preset(preset)
    not_applied = list(options.not_applied)
    for key, value in (config or {}).items():
        if key == 'compression':
            if value not in _COMPRESSIONS:
                raise BagError(
                    f'storage config: compression must be one of {", ".join(_COMPRESSIONS)}, '
                    f'got {value!r}'
                )
            options = replace(options, compression=_COMPRESSIONS[value])
        elif key == 'compressionLevel':
            levels = COMPRESSION_LEVELS['zstd']
            if value not in levels:
                raise BagError(
                    f'storage config: compressionLevel must be one of {", ".join(levels)}, '
                    f'got {value!r}'
                )
            options = replace(options, level=value)
        elif key == 'chunkSize':
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise BagError(
                    f'storage config: chunkSize must be an integer >= 1 (bytes), got {value!r}'
                )
            options = replace(options, chunk_size=value)
        elif key in NOT_APPLIED:
            if not (key == 'noChunkCRC' and value is True):  # what this writer does anyway
                not_applied.append(key)
        else:
            raise BagError(
                f'storage config: unknown McapWriterOptions key {key!r} (known: compression, '
                f'compressionLevel, chunkSize, {", ".join(NOT_APPLIED)})'
            )
    return replace(options, not_applied=tuple(dict.fromkeys(not_applied)))


def _compressor(options: WriterOptions) -> Callable[[bytes], bytes]:
    level = options.codec_level
    if options.compression == 'zstd':
        if sys.version_info >= (3, 14):
            from compression import zstd
        else:  # pragma: no cover - the pinned backport
            from backports import zstd
        return functools.partial(zstd.compress, level=level)
    import lz4.frame

    return functools.partial(lz4.frame.compress, compression_level=level)


def apply_writer_options(storage: Any, options: WriterOptions) -> None:
    """Set chunk compression and chunk size on an open rosbags MCAP storage writer.

    rosbags' McapWriter compresses each chunk with ``storage.compressor`` and names it with
    ``storage.compression``; it closes a chunk itself past 1 MiB. Here a chunk is closed when
    it reaches ``options.chunk_size`` instead (explicit flushes and close still close it).
    """
    if options.compression:
        storage.compression = options.compression
        storage.compressor = _compressor(options)
    write, close_chunk = storage.write, storage.close_chunk
    chunk_size = options.chunk_size
    in_write = False

    def guarded_close_chunk() -> None:
        if not in_write:  # rosbags' own 1 MiB rule, inside write, is replaced by the one below
            close_chunk()

    def sized_write(connection: Any, timestamp: int, data: bytes | memoryview) -> None:
        nonlocal in_write
        in_write = True
        try:
            write(connection, timestamp, data)
        finally:
            in_write = False
        if storage.chunk.bio.tell() >= chunk_size:
            close_chunk()

    storage.close_chunk = guarded_close_chunk
    storage.write = sized_write
