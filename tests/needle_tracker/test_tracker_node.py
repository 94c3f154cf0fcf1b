"""needle_tracker as a process: one estimate per tick, same numbers as the in-process core."""

from __future__ import annotations

import sys
import time
from pathlib import Path

FEEDER = str(Path(__file__).resolve().parent / 'fixtures' / 'tick_feeder.py')
DT_NS = 10_000_000
ARGS = ['--ros-args', '-p', 'control_period_s:=0.01', '-p', 'frame_period_s:=0.05']


def _lines(proc):
    """The feeder's stdout lines (it exits after DONE)."""
    out, err = proc.communicate(timeout=60.0)
    lines = out.splitlines()
    assert 'MATCHED' in lines, err
    assert lines[-1] == 'DONE', (lines[-3:], err)
    assert not [ln for ln in lines if ln.startswith('TIMEOUT')], (lines, err)
    return lines


def test_ultrasound_tracker_lockstep_and_bad_image(ros_env, spawn):
    ticks, bad_tick = 31, 20
    tracker = spawn([sys.executable, '-m', 'needle_tracker.tracker_node', *ARGS], env=ros_env)
    feeder = spawn([FEEDER, 'tracker', str(ticks), str(bad_tick)], env=ros_env)
    lines = _lines(feeder)
    est = [ln.split() for ln in lines if ln.startswith('EST')]
    status = [ln.split() for ln in lines if ln.startswith('STATUS')]
    debug = [ln.split() for ln in lines if ln.startswith('DEBUG')]
    count = next(ln.split() for ln in lines if ln.startswith('COUNT'))
    # exactly one estimate and one status per tick, with the tick's stamp
    assert [int(e[1]) for e in est] == [k * DT_NS for k in range(ticks)]
    assert count[1:] == [str(ticks), str(ticks)]
    for _, _, frame_id, child, same, _ in est:
        assert (frame_id, child) == ('tissue', 'needle_tip_estimate')
        assert same == '1'  # bit-identical to TrackerCore given the same inputs
    # the node's status word and level follow the core's; the bad image is counted
    levels = {'tracking': 0, 'predicting': 1, 'lost': 2}
    for (_, _, _, _, _, ref_status), st in zip(est, status, strict=True):
        assert st[2:5] == ['needle_tracker', ref_status, str(levels[ref_status])]
    bad = {int(st[1]): st[6] for st in status}
    assert all(v == 'bad=0.0' for t, v in bad.items() if t < bad_tick * DT_NS)
    assert bad[bad_tick * DT_NS] == 'bad=1.0'
    assert any(e[5] == 'tracking' for e in est)  # the chain did find the needle
    # the bad frame did not stand in for the tick's frame: the valid one that followed was
    # used (the estimates equal the reference given the valid frames), so every frame tick
    # has its rgb8 overlay
    assert [int(d[1]) for d in debug] == [k * DT_NS for k in range(0, ticks, 5)]
    assert all(d[2:] == ['rgb8', '256', '256'] for d in debug)
    assert tracker.poll() is None  # survived the wrong-encoding image


def test_ground_truth_feedback_is_exact(ros_env, spawn):
    ticks = 12
    tracker = spawn(
        [
            sys.executable,
            '-m',
            'needle_tracker.tracker_node',
            *ARGS,
            '-p',
            'feedback:=ground_truth',
        ],
        env=ros_env,
    )
    feeder = spawn([FEEDER, 'truth', str(ticks)], env=ros_env)
    lines = _lines(feeder)
    est = [ln.split() for ln in lines if ln.startswith('EST')]
    assert [int(e[1]) for e in est] == [k * DT_NS for k in range(ticks)]
    assert all(e[4] == '1' and e[5] == 'tracking' for e in est)
    assert not [ln for ln in lines if ln.startswith('DEBUG')]
    assert tracker.poll() is None


def test_image_trigger_computes_one_tick_per_image(ros_env, spawn):
    ticks = 31
    tracker = spawn(
        [sys.executable, '-m', 'needle_tracker.tracker_node', *ARGS, '-p', 'trigger:=image'],
        env=ros_env,
    )
    feeder = spawn([FEEDER, 'replay', str(ticks)], env=ros_env)
    lines = _lines(feeder)
    est = [ln.split() for ln in lines if ln.startswith('EST')]
    frame_stamps = [k * DT_NS for k in range(0, ticks, 5)]
    assert [int(e[1]) for e in est] == frame_stamps
    assert all(e[4] == '1' for e in est)  # same as TrackerCore stepped on the frame stamps
    assert any(e[5] == 'tracking' for e in est)
    assert tracker.poll() is None


def test_descriptors_show_read_only_and_ranges_and_rclpy_refuses_read_only_sets(
    ros_env, spawn, ros2
):
    """`ros2 param describe` shows what the parameter table says (declare_parameters)."""
    spawn([sys.executable, '-m', 'needle_tracker.tracker_node', *ARGS], env=ros_env)
    deadline = time.monotonic() + 120.0
    while True:  # the node's parameter services appear once it is built
        described = ros2(ros_env, 'param', 'describe', '/needle_tracker', 'em_rate_hz')
        if described.returncode == 0 or time.monotonic() > deadline:
            break
    assert described.returncode == 0, described.stderr
    assert 'Read only: true' in described.stdout
    assert 'Min value: 0.0' in described.stdout and 'Max value: 10000.0' in described.stdout
    tunable = ros2(ros_env, 'param', 'describe', '/needle_tracker', 'debug_image')
    assert 'Read only' not in tunable.stdout, tunable.stdout
    refused = ros2(ros_env, 'param', 'set', '/needle_tracker', 'em_rate_hz', '40.0')
    assert refused.stderr.strip() == (
        'Setting parameter failed: Trying to set a read-only parameter: em_rate_hz.'
    )
    accepted = ros2(ros_env, 'param', 'set', '/needle_tracker', 'debug_image', 'false')
    assert accepted.stdout.strip() == 'Set parameter successful', accepted.stderr
