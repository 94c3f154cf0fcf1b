"""`ros2 bag play`: record -> play -> record gives the same messages; rate, remap and /clock."""

from __future__ import annotations

import shutil
import signal
import subprocess
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

ROS2 = shutil.which('ros2') or str(Path(__file__).resolve().parents[2] / '.venv/bin/ros2')
WAIT_S = 20.0
COUNT = 40
TOPICS = ['/bag/string', '/bag/pose', '/bag/image', '/bag/latched']
# Wait before play so the second recorder has subscribed to the player's topics (s).
PLAY_DELAY_S = '1.5'


def wait_for(predicate, timeout_s: float = WAIT_S) -> bool:
    """Poll `predicate` every 20 ms until true; False after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def payloads(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    """{topic: [(log_time, payload bytes)]} in log-time order, read with the mcap library."""
    found: dict[str, list[tuple[int, bytes]]] = {}
    with next(bag.glob('*.mcap')).open('rb') as stream:
        for _schema, channel, message in make_reader(stream).iter_messages():
            found.setdefault(channel.topic, []).append((message.log_time, message.data))
    return found


def record(spawn, ros_env, out: Path, topics: list[str]) -> subprocess.Popen:
    """A recorder of `topics` into `out`, returned once the bag folder exists."""
    rec = spawn([ROS2, 'bag', 'record', '-o', str(out), '--topics', *topics], env=ros_env)
    assert wait_for(lambda: any(out.glob('*.mcap')) or rec.poll() is not None)
    assert rec.poll() is None, rec.stderr.read()
    return rec


def finish(rec: subprocess.Popen) -> None:
    """SIGINT the recorder and require exit 0."""
    time.sleep(0.5)
    rec.send_signal(signal.SIGINT)
    assert rec.wait(timeout=WAIT_S) == 0, rec.stderr.read()


def play(ros_env, bag: Path, *extra: str) -> None:
    """Run `ros2 bag play` to its end (exit 0)."""
    result = subprocess.run(
        [ROS2, 'bag', 'play', str(bag), *extra],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stderr


@pytest.fixture
def recorded(tmp_path, ros_env, spawn, fixture_script, read_line) -> Path:
    """A bag of the fixture graph (talkers stopped afterwards)."""
    talkers = spawn([fixture_script('bag_talkers.py'), str(COUNT)], env=ros_env)
    assert read_line(talkers, WAIT_S) == 'LATCHED'
    out = tmp_path / 'first'
    rec = record(spawn, ros_env, out, TOPICS)
    done = 0
    while done < 3:
        done += read_line(talkers, WAIT_S).startswith('PUBLISHED')
    finish(rec)
    talkers.kill()
    talkers.wait(timeout=WAIT_S)
    return out


def test_record_play_record_identical(tmp_path, ros_env, spawn, recorded) -> None:
    first = payloads(recorded)
    assert {t: len(v) for t, v in first.items()} == {
        '/bag/string': COUNT,
        '/bag/pose': COUNT,
        '/bag/image': COUNT,
        '/bag/latched': 1,
    }
    out = tmp_path / 'second'
    rec = record(spawn, ros_env, out, TOPICS)
    play(ros_env, recorded, '-d', PLAY_DELAY_S)
    finish(rec)
    second = payloads(out)
    for topic in TOPICS:
        assert [p for _t, p in second[topic]] == [p for _t, p in first[topic]], topic
    # Timing is kept: the spacing of the replayed string topic matches the recording.
    span1 = first['/bag/string'][-1][0] - first['/bag/string'][0][0]
    span2 = second['/bag/string'][-1][0] - second['/bag/string'][0][0]
    assert span2 == pytest.approx(span1, rel=0.25, abs=0.1e9)


def test_play_rate_remap_topics_and_clock(tmp_path, ros_env, spawn, recorded) -> None:
    first = payloads(recorded)
    out = tmp_path / 'fast'
    rec = record(spawn, ros_env, out, ['/renamed', '/clock', '/bag/pose'])
    play(
        ros_env,
        recorded,
        '-r',
        '2',
        '--topics',
        '/bag/string',
        '--remap',
        '/bag/string:=/renamed',
        '--clock',
        '50',
        '-d',
        PLAY_DELAY_S,
    )
    finish(rec)
    second = payloads(out)
    assert '/bag/pose' not in second  # not selected with --topics
    assert [p for _t, p in second['/renamed']] == [p for _t, p in first['/bag/string']]
    span1 = first['/bag/string'][-1][0] - first['/bag/string'][0][0]
    span2 = second['/renamed'][-1][0] - second['/renamed'][0][0]
    assert span2 == pytest.approx(span1 / 2, rel=0.3, abs=0.1e9)
    assert len(second['/clock']) >= 5

    from rclpy_zenoh import typesupport

    clock_cls = typesupport.message_class('rosgraph_msgs/msg/Clock')
    stamps = [typesupport.deserialize(p, clock_cls).clock for _t, p in second['/clock']]
    ns = [s.sec * 10**9 + s.nanosec for s in stamps]
    assert ns == sorted(ns)
    t0 = first['/bag/string'][0][0]
    assert t0 - 0.2e9 <= ns[0] and ns[-1] <= first['/bag/string'][-1][0] + 0.2e9


def test_record_with_sim_time_from_played_clock(tmp_path, ros_env, spawn, recorded) -> None:
    first = payloads(recorded)
    out = tmp_path / 'sim'
    rec = spawn(
        [ROS2, 'bag', 'record', '-o', str(out), '--use-sim-time', '--topics', '/bag/string'],
        env=ros_env,
    )
    assert wait_for(lambda: any(out.glob('*.mcap')) or rec.poll() is not None)
    play(ros_env, recorded, '--topics', '/bag/string', '--clock', '200', '-d', PLAY_DELAY_S)
    finish(rec)
    second = payloads(out)
    assert [p for _t, p in second['/bag/string']] == [p for _t, p in first['/bag/string']]
    # Stamps are /clock (bag) time: within a few clock periods of the original stamps.
    for (t1, _), (t2, _) in zip(first['/bag/string'][1:], second['/bag/string'][1:], strict=True):
        assert abs(t2 - t1) < 0.1e9


def test_play_killed_bag_without_reindex(tmp_path, ros_env, spawn, recorded) -> None:
    from rclpy_zenoh.bag.reindex import scan_mcap

    cut = tmp_path / 'cut'
    cut.mkdir()
    data = next(recorded.glob('*.mcap')).read_bytes()
    (cut / 'cut.mcap').write_bytes(data[: len(data) * 3 // 4])  # no summary, no metadata.yaml
    scanned = scan_mcap(cut / 'cut.mcap')
    by_topic = {c.topic: scanned.counts[cid] for cid, c in scanned.channels.items()}
    assert not scanned.complete and by_topic['/bag/string'] > 0
    out = tmp_path / 'from_cut'
    rec = record(spawn, ros_env, out, ['/bag/string'])
    play(ros_env, cut, '-d', PLAY_DELAY_S)
    finish(rec)
    assert len(payloads(out)['/bag/string']) == by_topic['/bag/string']
