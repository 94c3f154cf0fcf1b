"""The example plug-in law (examples/my_controller, `pd_spin`) in the controller node process:
selected by controller_type at start, and switched to (and from) with `ros2 param set`."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

FEEDER = str(Path(__file__).resolve().parent / 'fixtures' / 'controller_feeder.py')


def next_state(proc, read_line, timeout_s: float = 120.0) -> list[str]:
    """The fields of the next STATE line (t_ns, controller_type, switches, watchdog, done)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = read_line(proc, timeout_s=max(0.1, deadline - time.monotonic()))
        if line.startswith('STATE'):
            return line.split()[1:]
    pytest.fail(f'no STATE line within {timeout_s} s')


def state_with(proc, read_line, law: str, limit: int = 500) -> list[str]:
    for _ in range(limit):
        state = next_state(proc, read_line)
        if state[1] == law:
            return state
    pytest.fail(f'no state of {law} within {limit} ticks')


def test_plugin_law_selected_at_start_and_switched_by_param_set(ros_env, spawn, read_line, ros2):
    node = spawn(
        [
            sys.executable,
            '-m',
            'needle_controller.controller_node',
            '--ros-args',
            '-p',
            'controller_type:=pd_spin',
        ],
        env=ros_env,
    )
    feeder = spawn([FEEDER, '--ticks', '100000', '--pace-s', '0.02'], env=ros_env)
    assert read_line(feeder, 60.0) == 'READY'
    first = next_state(feeder, read_line)
    assert first[1] == 'pd_spin' and float(first[2]) == 0.0  # selected, no switch yet
    # the law's parameters are node parameters, declared from its constructor
    gain = ros2(ros_env, 'param', 'get', '/needle_controller', 'pd_spin.kd_per_m')
    assert gain.stdout == 'Double value is: 64.0\n', gain.stderr

    away = ros2(ros_env, 'param', 'set', '/needle_controller', 'controller_type', 'fallahi_pwm_smc')
    assert away.stdout == 'Set parameter successful\n', away.stderr
    assert float(state_with(feeder, read_line, 'fallahi_pwm_smc')[2]) == 1.0
    back = ros2(ros_env, 'param', 'set', '/needle_controller', 'controller_type', 'pd_spin')
    assert back.stdout == 'Set parameter successful\n', back.stderr
    assert float(state_with(feeder, read_line, 'pd_spin')[2]) == 2.0
    got = ros2(ros_env, 'param', 'get', '/needle_controller', 'controller_type')
    assert got.stdout == 'String value is: pd_spin\n'
    node.kill()
    node.wait(5.0)
    log = node.stderr.read()
    assert 'controller_type: fallahi_pwm_smc -> pd_spin at t=' in log
