"""``ros2 topic list/info``, ``ros2 node list/info``, ``ros2 service list``: subprocesses
against the cli_talker fixture, layouts compared with ros2cli's."""

from __future__ import annotations

import time

import pytest


@pytest.fixture
def talker(ros_env, spawn, fixture_script, read_line):
    """The cli_talker fixture, READY."""
    proc = spawn([fixture_script('cli_talker.py')], env=ros_env)
    assert read_line(proc, 15.0) == 'READY'
    return proc


def test_topic_list_and_info(ros_env, talker, ros2):
    plain = ros2(ros_env, 'topic', 'list')
    assert plain.returncode == 0, plain.stderr
    assert plain.stdout.splitlines() == ['/cli/chatter', '/cli/in', '/parameter_events', '/rosout']
    typed = ros2(ros_env, 'topic', 'list', '-t')
    assert typed.stdout.splitlines() == [
        '/cli/chatter [std_msgs/msg/String]',
        '/cli/in [std_msgs/msg/String]',
        '/parameter_events [rcl_interfaces/msg/ParameterEvent]',
        '/rosout [rcl_interfaces/msg/Log]',
    ]
    info = ros2(ros_env, 'topic', 'info', '/cli/chatter')
    assert info.returncode == 0, info.stderr
    assert info.stdout == 'Type: std_msgs/msg/String\nPublisher count: 1\nSubscription count: 0\n'
    verbose = ros2(ros_env, 'topic', 'info', '-v', 'cli/in')
    lines = verbose.stdout.split('\n\n')
    assert lines[:2] == ['Type: std_msgs/msg/String', 'Publisher count: 0']
    assert lines[2] == 'Subscription count: 1'
    assert lines[3].startswith('Node name: cli_talker\nNode namespace: /\n')
    assert 'Endpoint type: SUBSCRIPTION' in lines[3]
    assert 'Topic type hash: RIHS01_' in lines[3]
    assert '  Reliability: RELIABLE' in lines[3]
    unknown = ros2(ros_env, 'topic', 'info', '/nope')
    assert (unknown.returncode, unknown.stdout) == (1, '')
    assert unknown.stderr == "Unknown topic '/nope'\n"


def test_node_list_info_and_hidden(ros_env, talker, spawn, ros2):
    # A long-running CLI verb: its hidden helper node and its endpoints must not be listed.
    echo = spawn([*ros2.command, 'topic', 'echo', '/hidden/only', 'std_msgs/msg/String'],
                 env=ros_env)  # fmt: skip
    echo_node = f'/_ros2cli_{echo.pid}'
    deadline = time.monotonic() + 15.0  # the echo process starts up meanwhile
    every: list[str] = []
    while echo_node not in every and time.monotonic() < deadline:
        every = ros2(ros_env, 'node', 'list', '-a').stdout.splitlines()
    assert echo_node in every and '/cli_talker' in every
    assert every == sorted(every)
    nodes = ros2(ros_env, 'node', 'list')
    assert nodes.returncode == 0, nodes.stderr
    assert nodes.stdout == '/cli_talker\n'
    topics = ros2(ros_env, 'topic', 'list').stdout.splitlines()
    assert '/hidden/only' not in topics
    hidden = ros2(ros_env, 'topic', 'list', '--include-hidden-topics').stdout.splitlines()
    assert '/hidden/only' in hidden
    info = ros2(ros_env, 'node', 'info', '/cli_talker')
    assert info.returncode == 0, info.stderr
    text = info.stdout
    assert text.startswith(
        '/cli_talker\n  Subscribers:\n    /cli/in: std_msgs/msg/String\n  Publishers:\n'
        '    /cli/chatter: std_msgs/msg/String\n'
    )
    assert '  Service Servers:\n    /cli/set_flag: std_srvs/srv/SetBool\n' in text
    assert '    /cli_talker/get_parameters: rcl_interfaces/srv/GetParameters\n' in text
    assert text.endswith('  Service Clients:\n\n  Action Servers:\n\n  Action Clients:\n\n')
    missing = ros2(ros_env, 'node', 'info', '/ghost')
    assert (missing.returncode, missing.stderr) == (1, "Unable to find node '/ghost'\n")


def test_service_list(ros_env, talker, ros2):
    typed = ros2(ros_env, 'service', 'list', '-t')
    assert typed.returncode == 0, typed.stderr
    lines = typed.stdout.splitlines()
    assert lines[0] == '/cli/set_flag [std_srvs/srv/SetBool]'
    assert '/cli_talker/list_parameters [rcl_interfaces/srv/ListParameters]' in lines
    assert (
        '/cli_talker/get_type_description '
        '[type_description_interfaces/srv/GetTypeDescription]' in lines
    )
    # the SetBool service, the six parameter services and the type description service
    assert len(lines) == 8
    assert ros2(ros_env, 'service', 'list').stdout.splitlines()[0] == '/cli/set_flag'


def test_argparse_errors_exit_2(ros_env, ros2):
    bad = ros2(ros_env, 'topic', 'hz')
    assert bad.returncode == 2
    assert 'the following arguments are required: topic_name' in bad.stderr
    assert 'Traceback' not in bad.stderr
