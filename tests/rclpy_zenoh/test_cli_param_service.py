"""``ros2 param list/get/set/dump`` and ``ros2 service call`` against the cli_talker fixture."""

from __future__ import annotations

import pytest
import yaml


@pytest.fixture
def talker(ros_env, spawn, fixture_script, read_line):
    """The cli_talker fixture, READY."""
    proc = spawn([fixture_script('cli_talker.py')], env=ros_env)
    assert read_line(proc, 15.0) == 'READY'
    return proc


NAMES = ['gain', 'label', 'limits.max_speed_mps', 'start_type_description_service', 'use_sim_time']


def test_param_list_get(ros_env, talker, ros2):
    one = ros2(ros_env, 'param', 'list', '/cli_talker')
    assert one.returncode == 0, one.stderr
    assert one.stdout.splitlines() == [f'  {n}' for n in NAMES]
    every = ros2(ros_env, 'param', 'list')
    assert every.stdout.splitlines() == ['/cli_talker:'] + [f'  {n}' for n in NAMES]
    assert ros2(ros_env, 'param', 'get', '/cli_talker', 'gain').stdout == 'Double value is: 1.5\n'
    assert (
        ros2(ros_env, 'param', 'get', 'cli_talker', 'label').stdout == 'String value is: talker\n'
    )
    assert (
        ros2(ros_env, 'param', 'get', '/cli_talker', 'use_sim_time').stdout
        == 'Boolean value is: False\n'
    )
    unset = ros2(ros_env, 'param', 'get', '/cli_talker', 'nope')
    assert (unset.returncode, unset.stderr) == (1, 'Parameter not set\n')
    ghost = ros2(ros_env, 'param', 'get', '/ghost', 'gain')
    assert (ghost.returncode, ghost.stderr) == (1, 'Node not found\n')


def test_param_set_and_dump(ros_env, talker, ros2):
    ok = ros2(ros_env, 'param', 'set', '/cli_talker', 'gain', '2.5')
    assert (ok.returncode, ok.stdout) == (0, 'Set parameter successful\n')
    refused = ros2(ros_env, 'param', 'set', '/cli_talker', 'gain', '-1.0')
    assert (refused.returncode, refused.stdout) == (0, '')
    assert refused.stderr == 'Setting parameter failed: gain must be > 0\n'
    wrong_type = ros2(ros_env, 'param', 'set', '/cli_talker', 'label', '1e3')  # YAML 1.1: str
    assert wrong_type.stdout == 'Set parameter successful\n', wrong_type.stderr
    dump = ros2(ros_env, 'param', 'dump', '/cli_talker')
    assert dump.returncode == 0, dump.stderr
    assert dump.stdout.startswith('/cli_talker:\n  ros__parameters:\n    gain: 2.5\n')
    assert yaml.safe_load(dump.stdout) == {
        '/cli_talker': {
            'ros__parameters': {
                'gain': 2.5,
                'label': '1e3',
                'limits': {'max_speed_mps': 0.25},
                'start_type_description_service': True,
                'use_sim_time': False,
            }
        }
    }


def test_service_call(ros_env, talker, ros2):
    call = ros2(ros_env, 'service', 'call', '/cli/set_flag', 'std_srvs/srv/SetBool', '{data: true}')
    assert call.returncode == 0, call.stderr
    assert call.stdout == (
        'requester: making request: std_srvs.srv.SetBool_Request(data=True)\n\n'
        "response:\nstd_srvs.srv.SetBool_Response(success=True, message='was False')\n\n"
    )
    again = ros2(ros_env, 'service', 'call', 'cli/set_flag', 'std_srvs/SetBool')
    assert "std_srvs.srv.SetBool_Response(success=True, message='was True')" in again.stdout
    bad_type = ros2(ros_env, 'service', 'call', '/cli/set_flag', 'std_srvs/srv/Nope')
    assert (bad_type.returncode, bad_type.stderr) == (1, 'The passed service type is invalid\n')
    bad_yaml = ros2(ros_env, 'service', 'call', '/cli/set_flag', 'std_srvs/srv/SetBool', '{')
    assert bad_yaml.returncode == 1 and 'YAML' in bad_yaml.stderr
    assert 'Traceback' not in bad_yaml.stderr + bad_type.stderr
