"""Time, Duration, clocks, and sim time driven by a /clock publisher in another process."""

from __future__ import annotations

import queue
import subprocess
import threading
import time
from collections.abc import Iterator

import pytest

import rclpy
from rclpy.clock import Clock, ClockType, JumpThreshold, ROSClock
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time

WAIT_S = 10.0


def wait_line(proc: subprocess.Popen, prefix: str, timeout: float = WAIT_S) -> str:
    """The first stdout line of `proc` starting with `prefix` (fails on timeout or exit)."""
    lines = getattr(proc, 'lines_queue', None)
    if lines is None:
        lines = proc.lines_queue = queue.Queue()

        def pump() -> None:
            for line in proc.stdout:
                lines.put(line)
            lines.put(None)

        threading.Thread(target=pump, daemon=True).start()
    deadline = time.monotonic() + timeout
    while (remaining := deadline - time.monotonic()) > 0:
        try:
            line = lines.get(timeout=remaining)
        except queue.Empty:
            break
        if line is None:
            lines.put(None)
            break
        if line.startswith(prefix):
            return line.strip()
    pytest.fail(f'no {prefix!r} line from {proc.args} (exit code {proc.poll()})')


@pytest.fixture
def ctx(ros_env: dict[str, str]) -> Iterator[Context]:
    """An initialised private context, shut down afterwards."""
    context = Context()
    rclpy.init(context=context, args=[])
    yield context
    context.try_shutdown()


def test_time_sim_time_timer_follows_clock(ctx, ros_env, spawn, fixture_script) -> None:
    from rosgraph_msgs.msg import Clock as ClockMsg

    proc = spawn([fixture_script('node_simtime.py')], env=ros_env)
    assert wait_line(proc, 'READY') == 'READY 0'  # Time(0) before the first /clock
    node = Node('clock_pub', context=ctx)
    pub = node.create_publisher(
        ClockMsg, '/clock', QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
    )
    deadline = time.monotonic() + WAIT_S
    while node.count_subscribers('/clock') < 1 and time.monotonic() < deadline:
        time.sleep(0.02)
    # 3 s of sim time (from t=100 s) in 0.1 s steps over ~0.3 s of wall time: the 0.5 s timer
    # ticks on sim time (about 6 times), each tick stamped with sim time.
    for step in range(1, 31):
        pub.publish(ClockMsg(clock=Time(seconds=100 + step * 0.1).to_msg()))
        time.sleep(0.01)
    ticks = [int(wait_line(proc, 'TICK').split()[1]) for _ in range(3)]
    assert all(100e9 <= t <= 103.1e9 for t in ticks), ticks
    assert ticks == sorted(ticks)
    node.destroy_node()


def test_time_arithmetic_and_errors() -> None:
    t = Time(seconds=1, nanoseconds=500)
    assert (t + Duration(seconds=2)).nanoseconds == 3_000_000_500
    assert (t - Time(seconds=1)).nanoseconds == 500
    assert t.seconds_nanoseconds() == (1, 500)
    assert Time.from_msg(t.to_msg()).nanoseconds == t.nanoseconds
    with pytest.raises(ValueError):
        Time(seconds=-1)
    with pytest.raises(TypeError):
        _ = t - Time(seconds=1, clock_type=ClockType.ROS_TIME)
    with pytest.raises(TypeError):
        _ = t < Time(clock_type=ClockType.STEADY_TIME)
    assert Duration(seconds=1.5) > Duration(seconds=1)
    assert Duration.from_msg(Duration(seconds=-1.5).to_msg()) == Duration(seconds=-1.5)


def test_time_ros_clock_override_and_jump_callbacks() -> None:
    clock = Clock(clock_type=ClockType.ROS_TIME)
    assert isinstance(clock, ROSClock)
    jumps: list = []
    clock.create_jump_callback(
        JumpThreshold(min_forward=Duration(seconds=1), min_backward=None),
        post_callback=jumps.append,
    )
    clock._set_ros_time_is_active(True)
    assert clock.now().nanoseconds == 0
    clock.set_ros_time_override(Time(seconds=5, clock_type=ClockType.ROS_TIME))
    assert clock.now().nanoseconds == 5_000_000_000
    assert len(jumps) == 2  # activation, then a 5 s forward jump
    assert jumps[1].delta == Duration(seconds=5)
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    assert steady.now().clock_type == ClockType.STEADY_TIME
