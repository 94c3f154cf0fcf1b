"""`ros2 bag record` against a fixture graph, read back with independent readers.

The bag is checked with the `mcap` library and with rosbags' AnyReader (neither is our code);
per-topic counts must equal what the fixture reports having published, and the latched
(transient-local) message published before the recorder started must be in the bag.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from rclpy_zenoh import typesupport

ROS2 = shutil.which('ros2') or str(Path(__file__).resolve().parents[2] / '.venv/bin/ros2')
WAIT_S = 20.0
COUNT = 40
TOPICS = {
    '/bag/string': 'std_msgs/msg/String',
    '/bag/pose': 'geometry_msgs/msg/PoseStamped',
    '/bag/image': 'sensor_msgs/msg/Image',
    '/bag/latched': 'std_msgs/msg/String',
}


def wait_for_lines(proc: subprocess.Popen, read_line, prefix: str, n: int) -> list[str]:
    """The next `n` stdout lines of `proc` that start with `prefix` (bounded by WAIT_S)."""
    found: list[str] = []
    deadline = time.monotonic() + WAIT_S
    while len(found) < n:
        line = read_line(proc, max(0.1, deadline - time.monotonic()))
        if line.startswith(prefix):
            found.append(line)
    return found


def stop(proc: subprocess.Popen, sig: int = signal.SIGINT) -> int:
    """Send `sig` and wait for the exit code (bounded)."""
    proc.send_signal(sig)
    return proc.wait(timeout=WAIT_S)


def record_fixture_graph(tmp_path, ros_env, spawn, fixture_script, read_line, *extra):
    """Latched topic first, then the recorder, then COUNT messages per talker; returns counts."""
    talkers = spawn([fixture_script('bag_talkers.py'), str(COUNT)], env=ros_env)
    assert read_line(talkers, WAIT_S) == 'LATCHED'
    out = tmp_path / 'bag1'
    rec = spawn([ROS2, 'bag', 'record', '-o', str(out), *extra], env=ros_env)
    published = {}
    for line in wait_for_lines(talkers, read_line, 'PUBLISHED', 3):
        _, topic, n = line.split()
        published[topic] = int(n)
    published['/bag/latched'] = 1
    time.sleep(0.5)  # the last samples are in flight
    assert stop(rec) == 0, rec.stderr.read()
    return out, published


@pytest.mark.parametrize(
    ('storage', 'codec'),
    [((), ''), (('--storage-preset-profile', 'zstd_fast'), 'zstd')],
    ids=['uncompressed', 'zstd_fast'],
)
def test_record_all_read_back_by_mcap_and_anyreader(
    tmp_path, ros_env, spawn, fixture_script, read_line, storage, codec
) -> None:
    out, published = record_fixture_graph(
        tmp_path, ros_env, spawn, fixture_script, read_line, '-a', *storage
    )
    files = sorted(out.glob('*.mcap'))
    assert len(files) == 1 and (out / 'metadata.yaml').is_file()

    # mcap library: indexed reader, ros2 profile, embedded message definitions.
    with files[0].open('rb') as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        by_topic = {c.topic: c for c in summary.channels.values()}
        for topic, type_name in TOPICS.items():
            channel = by_topic[topic]
            schema = summary.schemas[channel.schema_id]
            assert schema.name == type_name and schema.encoding == 'ros2msg' and schema.data
            assert channel.message_encoding == 'cdr'
            assert summary.statistics.channel_message_counts[channel.id] == published[topic]
        payloads = [m.data for _s, _c, m in reader.iter_messages(topics=['/bag/string'])]
        assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {codec}
    assert [
        typesupport.deserialize(p, typesupport.message_class(TOPICS['/bag/string'])).data
        for p in payloads
    ] == [f'hello {i}' for i in range(COUNT)]

    # rosbags AnyReader: decodes with the definitions stored in the bag.
    with AnyReader([out]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        for topic in TOPICS:
            assert counts[topic] == published[topic], topic
        latched = [c for c in reader.connections if c.topic == '/bag/latched']
        messages = list(reader.messages(connections=latched))
        assert reader.deserialize(messages[0][2], messages[0][0].msgtype).data == 'latched hello'
        images = [c for c in reader.connections if c.topic == '/bag/image']
        con, _t, raw = next(iter(reader.messages(connections=images)))
        image = reader.deserialize(raw, con.msgtype)
        assert (image.width, image.height, image.encoding) == (64, 48, 'mono8')

    # the copy of the metadata inside the MCAP (what a real `ros2 bag info` shows) names the
    # distro as metadata.yaml does
    with files[0].open('rb') as stream:
        records = {m.name: m.metadata for m in make_reader(stream).iter_metadata()}
    embedded = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    assert embedded['ros_distro'] == os.environ.get('ROS_DISTRO', 'jazzy')

    # metadata.yaml: rosbag2 version 9 layout.
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['ros_distro'] == embedded['ros_distro']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == [files[0].name]
    entries = {e['topic_metadata']['name']: e for e in info['topics_with_message_count']}
    for topic, type_name in TOPICS.items():
        meta = entries[topic]['topic_metadata']
        assert meta['type'] == type_name and meta['serialization_format'] == 'cdr'
        assert meta['type_description_hash'] == typesupport.type_hash(type_name)
        assert entries[topic]['message_count'] == published[topic]
        profiles = meta['offered_qos_profiles']
        assert isinstance(profiles, list) and len(profiles) == 1
        expected = 'transient_local' if topic == '/bag/latched' else 'volatile'
        assert profiles[0]['durability'] == expected
        assert profiles[0]['reliability'] == 'reliable' and profiles[0]['history'] == 'keep_last'
    assert info['message_count'] == sum(e['message_count'] for e in entries.values())
    assert info['duration']['nanoseconds'] > 0

    # ros2 bag info: rosbag2's layout.
    result = subprocess.run(
        [ROS2, 'bag', 'info', str(out)], env=ros_env, capture_output=True, text=True, timeout=30
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0] == ''
    labels = [
        'Files:',
        'Bag size:',
        'Storage id:',
        'ROS Distro:',
        'Duration:',
        'Start:',
        'End:',
        'Messages:',
        'Topic information:',
    ]
    for line, label in zip(lines[1:], labels, strict=False):
        assert line.startswith(label) and line[19 - 1] == ' ' and line[19] != ' ', line
    assert lines[3] == 'Storage id:        mcap'
    assert lines[5].startswith('Duration:          ') and lines[5].endswith('s')
    sec_text = lines[5].split()[1][:-1]
    assert len(sec_text.split('.')[1]) == 9
    assert lines[2].split()[-1] in ('B', 'KiB', 'MiB')
    rows = [ln.strip().removeprefix('Topic information: ') for ln in lines if 'Topic: ' in ln]
    assert (
        f'Topic: /bag/pose | Type: geometry_msgs/msg/PoseStamped | Count: {COUNT} | '
        'Serialization Format: cdr' in rows
    )

    result = subprocess.run(
        [ROS2, 'bag', 'info', '-t', str(out)],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 0 and set(TOPICS) <= set(result.stdout.split())


def test_record_refuses_existing_folder(tmp_path, ros_env) -> None:
    out = tmp_path / 'exists'
    out.mkdir()
    result = subprocess.run(
        [ROS2, 'bag', 'record', '-o', str(out), '-a'],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 1
    assert result.stderr.strip() == f"[ERROR] [ros2bag]: Output folder '{out}' already exists."
    assert list(out.iterdir()) == []


@pytest.mark.parametrize('verb', ['info', 'play', 'reindex'])
def test_not_a_bag(tmp_path, ros_env, verb) -> None:
    (tmp_path / 'notes.txt').write_text('not a bag')
    result = subprocess.run(
        [ROS2, 'bag', verb, str(tmp_path)],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 1
    assert result.stderr.startswith('[ERROR] [ros2bag]: ')
    assert 'Traceback' not in result.stderr
    missing = subprocess.run(
        [ROS2, 'bag', verb, str(tmp_path / 'missing')],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert missing.returncode == 1 and 'Traceback' not in missing.stderr
    assert missing.stderr.startswith('[ERROR] [ros2bag]: ')


def test_record_requires_topics_or_all(tmp_path, ros_env) -> None:
    result = subprocess.run(
        [ROS2, 'bag', 'record', '-o', str(tmp_path / 'x')],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert result.returncode == 1 and '[ERROR] [ros2bag]' in result.stderr
    assert not (tmp_path / 'x').exists()


@pytest.mark.parametrize(
    ('args', 'message'),
    [
        (
            ['--compression-format', 'zstd'],
            'Invalid choice: Cannot specify compression format without a compression mode.',
        ),
        (
            ['--compression-mode', 'message', '--compression-format', 'zstd'],
            'MCAP storage plugin does not support message compression',
        ),
        (['--compression-mode', 'file'], "compression mode 'file' is not supported"),
        (['--storage-config-file', 'missing.yaml'], 'cannot read the storage config file'),
    ],
)
def test_record_compression_errors(tmp_path, ros_env, args, message) -> None:
    result = subprocess.run(
        [ROS2, 'bag', 'record', '-a', '-o', str(tmp_path / 'x'), *args],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=30,
        cwd=tmp_path,
    )
    assert result.returncode == 1, result.stderr
    assert result.stderr.startswith(f'[ERROR] [ros2bag]: {message}'), result.stderr
    assert not (tmp_path / 'x').exists()
