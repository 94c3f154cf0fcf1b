"""``ros2 topic echo/pub/hz`` as subprocesses against the cli_talker fixture."""

from __future__ import annotations

import re
import signal
import time

import pytest

HZ_TOLERANCE = 0.02


@pytest.fixture
def talker(ros_env, spawn, fixture_script, read_line):
    """The cli_talker fixture (100 Hz on /cli/chatter), READY."""
    proc = spawn([fixture_script('cli_talker.py')], env=ros_env)
    assert read_line(proc, 15.0) == 'READY'
    return proc


def test_echo_once_yaml_field_csv(ros_env, talker, ros2):
    once = ros2(ros_env, 'topic', 'echo', '/cli/chatter', '--once')
    assert once.returncode == 0, once.stderr
    assert re.fullmatch(r'data: tick \d+\n---\n', once.stdout), once.stdout
    typed = ros2(ros_env, 'topic', 'echo', 'cli/chatter', 'std_msgs/msg/String', '--once',
                 '--field', 'data')  # fmt: skip
    assert re.fullmatch(r'tick \d+\n---\n', typed.stdout), typed.stdout
    csv = ros2(ros_env, 'topic', 'echo', '/cli/chatter', '--once', '--csv')
    assert re.fullmatch(r'tick \d+\n', csv.stdout), csv.stdout
    short = ros2(ros_env, 'topic', 'echo', '/cli/chatter', '--once', '-l', '2')
    assert short.stdout == 'data: ti...\n---\n'
    bad_field = ros2(ros_env, 'topic', 'echo', '/cli/chatter', '--once', '--field', 'nope')
    assert (bad_field.returncode, bad_field.stderr) == (1, "Invalid field value 'nope'\n")


def test_echo_errors(ros_env, talker, ros2):
    unknown = ros2(ros_env, 'topic', 'echo', '/nope')
    assert unknown.returncode == 1
    assert unknown.stderr == (
        'WARNING: topic [/nope] does not appear to be published yet\n'
        'Could not determine the type for the passed topic\n'
    )
    bad_type = ros2(ros_env, 'topic', 'echo', '/cli/chatter', 'std_msgs/msg/Nope')
    assert (bad_type.returncode, bad_type.stderr) == (1, 'The passed message type is invalid\n')


def test_echo_ctrl_c_is_quiet(ros_env, talker, spawn, read_line, ros2):
    proc = spawn([*ros2.command, 'topic', 'echo', '/cli/chatter'], env=ros_env)
    assert read_line(proc, 15.0).startswith('data: tick ')
    proc.send_signal(signal.SIGINT)
    assert proc.wait(10) == signal.SIGINT  # ros2cli: Ctrl-C exits 2, no traceback
    assert 'Traceback' not in proc.stderr.read()


def test_pub_once_reaches_listener(ros_env, talker, read_line, ros2):
    pub = ros2(ros_env, 'topic', 'pub', '-1', '/cli/in', 'std_msgs/msg/String', '{data: hello}')
    assert pub.returncode == 0, pub.stderr
    assert pub.stdout == (
        "publisher: beginning loop\npublishing #1: std_msgs.msg.String(data='hello')\n\n"
    )
    assert read_line(talker, 10.0) == 'HEARD hello'
    times = ros2(ros_env, 'topic', 'pub', '-t', '3', '-r', '20', '/cli/in', 'std_msgs/String',
                 'data: x')  # fmt: skip
    assert times.returncode == 0, times.stderr
    assert times.stdout.count('publishing #') == 3
    assert [read_line(talker, 10.0) for _ in range(3)] == ['HEARD x'] * 3


def test_pub_bad_input(ros_env, ros2):
    bad_yaml = ros2(ros_env, 'topic', 'pub', '-1', '/x', 'std_msgs/msg/String', '{data: [')
    assert bad_yaml.returncode == 1
    assert bad_yaml.stderr.startswith('the passed value needs to be a dictionary in YAML format')
    bad_field = ros2(ros_env, 'topic', 'pub', '-1', '/x', 'std_msgs/msg/String', '{dat: 1}')
    assert bad_field.returncode == 1 and bad_field.stderr.startswith('Failed to populate field')
    bad_type = ros2(ros_env, 'topic', 'pub', '-1', '/x', 'std_msgs/msg/Strin')
    assert (bad_type.returncode, bad_type.stderr) == (1, 'The passed message type is invalid\n')
    for proc in (bad_yaml, bad_field, bad_type):
        assert 'Traceback' not in proc.stderr


def test_hz_100hz_within_tolerance(ros_env, talker, spawn, read_line, ros2):
    proc = spawn([*ros2.command, 'topic', 'hz', '/cli/chatter'], env=ros_env)
    rates = []
    deadline = time.monotonic() + 15.0
    while len(rates) < 3 and time.monotonic() < deadline:
        line = read_line(proc, 5.0)
        match = re.fullmatch(r'average rate: (\d+\.\d{3})', line)
        if match:
            rates.append(float(match.group(1)))
            stats = read_line(proc, 5.0)
            assert re.fullmatch(
                r'min: \d+\.\d{3}s max: \d+\.\d{3}s std dev: \d+\.\d{5}s window: \d+', stats
            ), stats
    assert len(rates) == 3
    assert rates[-1] == pytest.approx(100.0, rel=HZ_TOLERANCE)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(10) == signal.SIGINT
