"""Time, Duration, clocks, and sim time driven by a /clock publisher in another process."""

from __future__ import annotations

import time

import pytest

from rclpy.clock import Clock, ClockType, JumpThreshold, ROSClock
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time

WAIT_S = 10.0


def test_time_sim_time_timer_follows_clock(wait_line, ctx, ros_env, spawn, fixture_script) -> None:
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
