"""The tick grid helpers: stamps <-> ns, frame ticks, period checks."""

from __future__ import annotations

import pytest

from needle_plant.ticks import (
    TickError,
    frames_per_tick,
    is_frame_tick,
    ns_to_s,
    ns_to_stamp,
    period_ns,
    stamp_to_ns,
    tick_index,
)


def test_stamp_round_trip_is_exact():
    for t_ns in (0, 1, 999_999_999, 1_000_000_000, 10_000_000 * 12_345, 2**62):
        sec, nanosec = ns_to_stamp(t_ns)
        assert 0 <= nanosec < 1_000_000_000
        assert stamp_to_ns(sec, nanosec) == t_ns
    assert ns_to_stamp(1_250_000_000) == (1, 250_000_000)
    with pytest.raises(TickError, match='>= 0 ns, got -1'):
        ns_to_stamp(-1)


def test_period_and_tick_index():
    assert period_ns('control_period_s', 0.01) == 10_000_000
    assert period_ns('control_period_s', 0.001) == 1_000_000
    for bad in (0.0, -0.01, float('nan'), float('inf'), 1e-7):
        with pytest.raises(TickError, match='control_period_s must be in'):
            period_ns('control_period_s', bad)
    with pytest.raises(TickError, match='number of seconds'):
        period_ns('control_period_s', 'fast')
    dt = period_ns('control_period_s', 0.01)
    assert tick_index(123 * dt, dt) == 123
    assert ns_to_s(123 * dt) == 123 * dt * 1e-9
    with pytest.raises(TickError, match='not on the 10000000 ns control grid'):
        tick_index(123 * dt + 1, dt)


def test_frames_per_tick_and_frame_ticks():
    assert frames_per_tick(0.01, 0.05) == 5
    assert frames_per_tick(0.01, 0.01) == 1
    assert frames_per_tick(0.002, 0.05) == 25
    for frame in (0.015, 0.005, 0.0):
        with pytest.raises(TickError, match='frame_period_s'):
            frames_per_tick(0.01, frame)
    assert [k for k in range(12) if is_frame_tick(k, 5)] == [0, 5, 10]
