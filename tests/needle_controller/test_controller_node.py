"""The controller node as a process on a private router: lockstep, switching, watchdog, errors.

The feeder fixture (fixtures/controller_feeder.py) plays plant + tracker: per
tick it publishes joint states and a tip estimate, waits for the command of
that stamp, and sends the inputs again (duplicates). A duplicate of the tick
just computed makes the node re-send that tick's command unchanged (the plant
re-sends a tick when its command was lost), never compute a second one:
`parse` checks re-sent commands equal the first and keeps one per stamp.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import pytest

FEEDER = str(Path(__file__).resolve().parent / 'fixtures' / 'controller_feeder.py')
DT_NS = 10_000_000


def controller(spawn, env, *params: str):
    args = [sys.executable, '-m', 'needle_controller.controller_node']
    if params:
        args += ['--ros-args'] + [a for p in params for a in ('-p', p)]
    return spawn(args, env=env)


def lines_until(proc, read_line, stop: str, timeout_s: float = 30.0) -> list[str]:
    out: list[str] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = read_line(proc, timeout_s=max(0.1, deadline - time.monotonic()))
        out.append(line)
        if line.startswith(stop):
            return out
    pytest.fail(f'no {stop!r} line within {timeout_s} s; got {out[-5:]}')


def parse(lines: list[str]):
    cmds, states = [], []
    first: dict[int, str] = {}
    for line in lines:
        f = line.split()
        if f[0] == 'CMD':
            if int(f[1]) in first:
                assert line == first[int(f[1])], 're-sent command differs from the first'
                continue
            first[int(f[1])] = line
            cmds.append((int(f[1]), float(f[2]), float(f[3]), float(f[4])))
        elif f[0] == 'STATE':
            states.append((int(f[1]), f[2], float(f[3]), float(f[4]), float(f[5]), f[6]))
    return cmds, states


def test_one_command_per_tick_with_the_matching_stamp(ros_env, spawn, read_line) -> None:
    node = controller(spawn, ros_env)
    feeder = spawn([FEEDER, '--ticks', '15'], env=ros_env)
    assert read_line(feeder, 30.0) == 'READY'
    lines = lines_until(feeder, read_line, 'END')
    assert not [ln for ln in lines if ln.startswith('NOCMD')], lines
    cmds, states = parse(lines)
    assert [c[0] for c in cmds] == [k * DT_NS for k in range(15)]  # once each, in order
    assert [s[0] for s in states] == [k * DT_NS for k in range(15)]
    for _, ins_vel, rot_pos, rot_vel in cmds:
        assert ins_vel == pytest.approx(0.002)  # fallahi_pwm_smc default insertion speed
        assert rot_pos == rot_pos  # a base-angle set-point (finite, not NaN)
        assert rot_vel != rot_vel  # NaN: the rotation joint is position-commanded
    assert {s[1] for s in states} == {'fallahi_pwm_smc'}
    assert {s[5] for s in states} == {'fallahi_pwm_smc'}  # DiagnosticStatus.message
    assert {(s[2], s[3], s[4]) for s in states} == {(0.0, 0.0, 0.0)}
    assert node.poll() is None


def test_param_set_switches_the_law_and_an_unknown_name_is_refused(
    ros_env, spawn, read_line, ros2
) -> None:
    node = controller(spawn, ros_env)
    feeder = spawn([FEEDER, '--ticks', '100000', '--pace-s', '0.02'], env=ros_env)
    assert read_line(feeder, 30.0) == 'READY'
    lines_until(feeder, read_line, 'STATE', 10.0)
    ok = ros2(ros_env, 'param', 'set', '/needle_controller', 'controller_type', 'rucker_smc')
    assert (ok.returncode, ok.stdout) == (0, 'Set parameter successful\n'), ok.stderr
    lines = lines_until(feeder, read_line, 'STATE', 10.0)
    while 'rucker_smc' not in lines[-1]:
        lines += lines_until(feeder, read_line, 'STATE', 10.0)
    _, states = parse(lines)
    first_rucker = states[-1]
    assert first_rucker[2] == 1.0  # switches
    before = [s for s in states if s[1] == 'fallahi_pwm_smc']
    assert before and before[-1][2] == 0.0
    more = lines_until(feeder, read_line, 'STATE', 10.0)
    more += lines_until(feeder, read_line, 'STATE', 10.0)
    cmds, _ = parse(more)
    assert cmds and all(c[3] == c[3] for c in cmds)  # rucker: rotation velocity commands

    refused = ros2(ros_env, 'param', 'set', '/needle_controller', 'controller_type', 'pid')
    assert refused.returncode == 0 and refused.stdout == ''
    assert refused.stderr.startswith("Setting parameter failed: unknown controller_type 'pid'")
    for name in ('duty_cycle_spinning', 'fallahi_pwm_smc', 'open_loop', 'rucker_smc'):
        assert name in refused.stderr
    read_only = ros2(
        ros_env, 'param', 'set', '/needle_controller', 'rucker_smc.lambda1_mps', '0.01'
    )
    assert read_only.stderr == (
        'Setting parameter failed: Trying to set a read-only parameter: rucker_smc.lambda1_mps.\n'
    )
    after = []
    for _ in range(5):
        after += lines_until(feeder, read_line, 'STATE', 10.0)
    _, states = parse(after)
    assert {s[1] for s in states} == {'rucker_smc'}  # the old law keeps running
    assert {s[2] for s in states} == {1.0}
    got = ros2(ros_env, 'param', 'get', '/needle_controller', 'controller_type')
    assert got.stdout == 'String value is: rucker_smc\n'
    node.kill()
    node.wait(5.0)
    t_switch = first_rucker[0] * 1e-9
    assert f'controller_type: fallahi_pwm_smc -> rucker_smc at t={t_switch:.3f}' in (
        node.stderr.read()
    )


def test_watchdog_holds_the_robot_when_estimates_stop(ros_env, spawn, read_line) -> None:
    controller(spawn, ros_env, 'watchdog_timeout_s:=0.05')
    feeder = spawn([FEEDER, '--ticks', '20', '--blind-after', '5', '--wait-s', '0.3'], env=ros_env)
    assert read_line(feeder, 30.0) == 'READY'
    lines = lines_until(feeder, read_line, 'END')
    cmds, states = parse(lines)
    by_t = {s[0]: s for s in states}
    # estimates up to tick 4 (t = 0.04 s); age > 0.05 s from tick 10 on
    assert [c[0] for c in cmds] == [k * DT_NS for k in [*range(5), *range(10, 20)]]
    for t_ns, ins_vel, rot_pos, _ in cmds:
        if t_ns >= 10 * DT_NS:
            assert by_t[t_ns][3] == 1.0  # watchdog
            assert ins_vel == 0.0
            assert rot_pos == 0.0  # held at the encoder reading (the feeder's rotation is 0)
        else:
            assert by_t[t_ns][3] == 0.0
            assert ins_vel > 0.0
    nocmd = [int(ln.split()[1]) for ln in lines if ln.startswith('NOCMD')]
    assert nocmd == [k * DT_NS for k in range(5, 10)]


def test_bad_messages_are_skipped_and_counted(ros_env, spawn, read_line) -> None:
    node = controller(spawn, ros_env)
    feeder = spawn([FEEDER, '--ticks', '5', '--bad'], env=ros_env)
    assert read_line(feeder, 30.0) == 'READY'
    lines = lines_until(feeder, read_line, 'END')
    cmds, _ = parse(lines)
    assert [c[0] for c in cmds] == [k * DT_NS for k in range(5)]
    assert all(c[1] == pytest.approx(0.002) for c in cmds)
    assert node.poll() is None
    node.kill()
    node.wait(5.0)
    err = node.stderr.read()
    assert 'skipped bad joint_states message' in err
    assert "names ['rotation', 'insertion'], expected ['insertion', 'rotation']" in err


def test_rucker_without_orientation_is_refused_at_run_time(ros_env, spawn, read_line, ros2) -> None:
    controller(spawn, ros_env)
    feeder = spawn([FEEDER, '--ticks', '30', '--no-orientation', '--pace-s', '0.02'], env=ros_env)
    assert read_line(feeder, 30.0) == 'READY'
    lines_until(feeder, read_line, 'STATE', 10.0)
    refused = ros2(ros_env, 'param', 'set', '/needle_controller', 'controller_type', 'rucker_smc')
    assert 'rucker_smc needs the tip orientation' in refused.stderr


def test_invalid_parameters_exit_with_status_2(ros_env, spawn) -> None:
    node = controller(spawn, ros_env, 'rucker_smc.lambda1_mps:=-0.001')
    assert node.wait(30.0) == 2
    assert 'rucker_smc.lambda1_mps must be > 0, got -0.001' in node.stderr.read()
