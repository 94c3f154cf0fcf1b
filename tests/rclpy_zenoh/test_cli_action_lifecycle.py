"""``ros2 action``, ``ros2 lifecycle`` and ``ros2 param describe`` against real node processes.

The expected text is ros2cli's (ros2action, ros2lifecycle, ros2param verbs of Jazzy).
"""

from __future__ import annotations

import pytest

ACTION = '/cli/fibonacci'
FIB = 'example_interfaces/action/Fibonacci'


@pytest.fixture
def nodes(ros_env, spawn, fixture_script, read_line):
    """The cli_action_lifecycle fixture, READY; returns the environment for ``ros2``."""
    proc = spawn([fixture_script('cli_action_lifecycle.py')], env=ros_env)
    assert read_line(proc, 15.0) == 'READY'
    return ros_env


def test_action_list_info_type(nodes, ros2):
    listed = ros2(nodes, 'action', 'list', '-t')
    assert (listed.returncode, listed.stdout) == (0, f'{ACTION} [{FIB}]\n'), listed.stderr
    assert ros2(nodes, 'action', 'list', '-c').stdout == '1\n'
    info = ros2(nodes, 'action', 'info', ACTION, '-t')
    assert info.stdout == (
        f'Action: {ACTION}\nAction clients: 0\nAction servers: 1\n    /cli_fib [{FIB}]\n'
    )
    assert ros2(nodes, 'action', 'type', ACTION).stdout == f'{FIB}\n'
    assert ros2(nodes, 'action', 'type', '/nope').returncode == 1
    node_info = ros2(nodes, 'node', 'info', '/cli_fib').stdout
    assert f'  Action Servers:\n    {ACTION}: {FIB}\n' in node_info


def test_action_send_goal_with_feedback_and_rejection(nodes, ros2):
    sent = ros2(nodes, 'action', 'send_goal', '-f', ACTION, FIB, '{order: 5}')
    assert sent.returncode == 0, sent.stderr
    out = sent.stdout
    assert 'Sending goal:\n     order: 5\n' in out
    assert 'Goal accepted with ID: ' in out
    assert 'Feedback:\n    sequence:\n- 0\n- 1\n- 1\n' in out
    assert out.endswith(
        'Result:\n    sequence:\n- 0\n- 1\n- 1\n- 2\n- 3\n- 5\n\n'
        'Goal finished with status: SUCCEEDED\n'
    )
    rejected = ros2(nodes, 'action', 'send_goal', ACTION, FIB, '{order: 99}')
    assert rejected.returncode == 0 and rejected.stdout.endswith('Goal was rejected.\n')
    bad = ros2(nodes, 'action', 'send_goal', ACTION, 'example_interfaces/action/Nope')
    assert (bad.returncode, bad.stderr) == (1, 'The passed action type is invalid\n')


def test_param_describe(nodes, ros2):
    described = ros2(nodes, 'param', 'describe', '/cli_fib', 'order_limit', 'use_sim_time')
    assert described.returncode == 0, described.stderr
    assert described.stdout == (
        'Parameter name: order_limit\n'
        '  Type: integer\n'
        '  Description: largest accepted order\n'
        '  Constraints:\n'
        '    Read only: true\n'
        '    Min value: 1\n'
        '    Max value: 50\n'
        '    Step: 1\n'
        'Parameter name: use_sim_time\n'
        '  Type: boolean\n'
        '  Constraints:\n'
    )


def test_lifecycle_nodes_get_list_set(nodes, ros2):
    assert ros2(nodes, 'lifecycle', 'nodes').stdout == '/cli_managed\n'
    assert ros2(nodes, 'lifecycle', 'get', '/cli_managed').stdout == 'unconfigured [1]\n'
    listed = ros2(nodes, 'lifecycle', 'list', 'cli_managed')
    assert listed.stdout == (
        '- configure [1]\n\tStart: unconfigured\n\tGoal: configuring\n'
        '- shutdown [5]\n\tStart: unconfigured\n\tGoal: shuttingdown\n'
    )
    unknown = ros2(nodes, 'lifecycle', 'set', '/cli_managed', 'activate')
    assert unknown.returncode == 1
    assert unknown.stderr.startswith('Unknown transition requested, available ones are:\n')
    done = ros2(nodes, 'lifecycle', 'set', '/cli_managed', 'configure')
    assert (done.returncode, done.stdout) == (0, 'Transitioning successful\n'), done.stderr
    assert ros2(nodes, 'lifecycle', 'get').stdout == '/cli_managed: inactive [2]\n'
    assert ros2(nodes, 'lifecycle', 'get', '/cli_fib').stderr == 'Node not found\n'
