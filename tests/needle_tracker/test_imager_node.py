"""needle_imager as a process: one mono8 frame per frame tick, stamped with the pose's tick."""

from __future__ import annotations

import sys
from pathlib import Path

FEEDER = str(Path(__file__).resolve().parent / 'fixtures' / 'tick_feeder.py')
TICKS = 23  # frame ticks (N = 5): 0, 5, 10, 15, 20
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


def test_imager_publishes_one_frame_per_frame_tick(ros_env, spawn):
    imager = spawn([sys.executable, '-m', 'needle_tracker.imager_node', *ARGS], env=ros_env)
    feeder = spawn([FEEDER, 'imager', str(TICKS)], env=ros_env)
    lines = _lines(feeder)
    images = [ln.split() for ln in lines if ln.startswith('IMAGE')]
    probes = [ln.split() for ln in lines if ln.startswith('PROBE')]
    frame_stamps = [k * DT_NS for k in range(TICKS) if k % 5 == 0]
    assert [int(f[1]) for f in images] == frame_stamps
    for _, _, encoding, h, w, frame_id, same in images:
        assert (encoding, h, w, frame_id) == ('mono8', '256', '256', 'us_probe')
        # bit-identical to the in-process ImagerCore fed the same poses (seed 0, stream 2)
        assert same == '1'
    assert [int(p[1]) for p in probes] == frame_stamps
    for _, _, frame_id, z, z_ref in probes:
        assert frame_id == 'tissue'
        assert float(z) == float(z_ref)  # tip depth minus the 2 mm probe lag
    assert imager.poll() is None


def test_imager_refuses_bad_parameters(ros_env, spawn):
    proc = spawn(
        [
            sys.executable,
            '-m',
            'needle_tracker.imager_node',
            '--ros-args',
            '-p',
            'frame_period_s:=0.025',
        ],
        env=ros_env,
    )
    assert proc.wait(timeout=20.0) == 2
    err = proc.stderr.read()
    assert 'frame_period_s' in err and 'integer multiple' in err
