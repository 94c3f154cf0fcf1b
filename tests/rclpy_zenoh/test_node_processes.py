"""Node behaviour in real processes: parameters from files and -p, signals, liveliness."""

from __future__ import annotations

import signal
import time

import pytest

from rclpy.context import Context
from rclpy.node import Node

WAIT_S = 10.0


def test_node_params_from_file_and_cli(wait_line, ros_env, spawn, fixture_script, tmp_path) -> None:
    params = tmp_path / 'params.yaml'
    params.write_text(
        'param_node:\n  ros__parameters:\n    rate: 2.5\n    name: from_file\n'
        '/**:\n  ros__parameters:\n    count: 7\n'
    )
    proc = spawn(
        [
            fixture_script('node_params.py'),
            '--ros-args',
            '--params-file',
            str(params),
            '-p',
            'name:=from_cli',
        ],
        env=ros_env,
    )
    assert wait_line(proc, 'PARAM rate') == 'PARAM rate=2.5'
    assert wait_line(proc, 'PARAM name') == "PARAM name='from_cli'"
    assert wait_line(proc, 'PARAM count') == 'PARAM count=7'
    assert wait_line(proc, 'PARAM use_sim_time') == 'PARAM use_sim_time=False'


def test_node_params_wrong_type_override_fails(ros_env, spawn, fixture_script) -> None:
    proc = spawn([fixture_script('node_params.py'), '--ros-args', '-p', 'rate:=10'], env=ros_env)
    _out, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode != 0
    assert 'InvalidParameterTypeException' in err
    assert (
        "Trying to set parameter 'rate' to '10' of type 'INTEGER', expecting type 'DOUBLE'" in err
    )


def test_node_unknown_ros_args_fail(ros_env, spawn, fixture_script) -> None:
    proc = spawn([fixture_script('node_params.py'), '--ros-args', '--bogus'], env=ros_env)
    _out, err = proc.communicate(timeout=WAIT_S)
    assert proc.returncode != 0
    assert 'UnknownROSArgsError' in err and '--bogus' in err


@pytest.mark.parametrize(
    ('signum', 'expected'),
    [(signal.SIGINT, 'KEYBOARD INTERRUPT'), (signal.SIGTERM, 'EXTERNAL SHUTDOWN')],
)
def test_node_signal_shutdown_paths(
    wait_line, ros_env, spawn, fixture_script, signum, expected
) -> None:
    proc = spawn([fixture_script('node_signals.py')], env=ros_env)
    wait_line(proc, 'READY')
    time.sleep(0.2)  # inside spin
    proc.send_signal(signum)
    assert wait_line(proc, expected) == expected
    assert wait_line(proc, 'FINALLY') == 'FINALLY ok=False'
    assert proc.wait(timeout=WAIT_S) == 0


def test_node_killed_process_vanishes_from_graph(
    wait_line, ctx, ros_env, spawn, fixture_script
) -> None:
    observer = Node('observer', context=ctx)
    proc = spawn([fixture_script('node_signals.py')], env=ros_env)
    wait_line(proc, 'READY')
    assert observer.wait_for_node('/signal_node', timeout=WAIT_S)
    assert 'signal_node' in observer.get_node_names()
    proc.kill()
    proc.wait(timeout=WAIT_S)
    graph = ctx._graph()
    assert graph.wait_for(lambda: 'signal_node' not in observer.get_node_names(), WAIT_S)
    # Each token is deleted on its own: the endpoint tokens may trail the node token.
    assert graph.wait_for(lambda: observer.count_publishers('/rosout') == 1, WAIT_S)
    assert observer.count_publishers('/rosout') == 1  # only the observer's own
    observer.destroy_node()


def test_node_names_remap_and_bare_parameters(ctx) -> None:
    node = Node(
        'orig',
        context=ctx,
        namespace='ns',
        cli_args=['--ros-args', '-r', '__node:=renamed', '-r', 'chatter:=/remapped'],
    )
    assert node.get_name() == 'renamed'
    assert node.get_namespace() == '/ns'
    assert node.get_fully_qualified_name() == '/ns/renamed'
    assert node.get_logger().name == 'ns.renamed'
    from std_msgs.msg import String

    assert node.create_publisher(String, 'chatter', 1).topic_name == '/remapped'
    assert node.create_publisher(String, '~/private', 1).topic_name == '/ns/renamed/private'
    assert sorted(node.get_parameters_by_prefix('')) == [
        'start_type_description_service',
        'use_sim_time',
    ]
    node.destroy_node()


def test_node_before_init_raises() -> None:
    from rclpy.exceptions import NotInitializedException

    with pytest.raises(NotInitializedException):
        Node('too_early', context=Context())
