"""The needle_planner node as a process: latched plan topics, moving target, bad parameters."""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
import pytest

from needle_planner.plan import build_plan
from needle_plant.ticks import stamp_to_ns

PLANNER = [sys.executable, '-m', 'needle_planner.planner_node', '--ros-args']
WAIT_S = 10.0


def _latched():
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )


def _spin_until(executor, done, timeout: float = WAIT_S) -> None:
    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)


def test_late_subscriber_gets_the_latched_plan(spawn, ros_env, wait_line, ctx):
    from geometry_msgs.msg import PointStamped
    from nav_msgs.msg import Path
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from visualization_msgs.msg import MarkerArray

    params = {'path': 'obstacle', 'target_m': [0.0, 0.01, 0.085]}
    proc = spawn(
        [*PLANNER, '-p', 'path:=obstacle', '-p', 'target_m:=[0.0, 0.01, 0.085]'],
        env=ros_env,
        stderr=subprocess.STDOUT,
    )
    assert 'plan published: path obstacle (561 samples)' in wait_line(proc, '[INFO]')
    time.sleep(0.5)  # the subscriber comes late: the plan was published before it existed
    node = Node('late_listener', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    got: dict[str, list] = {'path': [], 'target': [], 'obstacles': []}
    node.create_subscription(Path, '/needle/desired_path', got['path'].append, _latched())
    node.create_subscription(PointStamped, '/needle/target', got['target'].append, _latched())
    node.create_subscription(MarkerArray, '/needle/obstacles', got['obstacles'].append, _latched())
    try:
        _spin_until(executor, lambda: all(got.values()))
    finally:
        executor.shutdown()
        node.destroy_node()
    assert all(len(v) == 1 for v in got.values()), {k: len(v) for k, v in got.items()}
    plan = build_plan(params)
    (path,) = got['path']
    assert path.header.frame_id == 'tissue'
    pts = np.array([[q.pose.position.x, q.pose.position.y, q.pose.position.z] for q in path.poses])
    np.testing.assert_array_equal(pts, plan.samples)
    assert {stamp_to_ns(q.header.stamp.sec, q.header.stamp.nanosec) for q in path.poses} == {0}
    (target,) = got['target']
    assert target.header.frame_id == 'tissue'
    assert (target.point.x, target.point.y, target.point.z) == (0.0, 0.01, 0.085)
    (markers,) = got['obstacles']
    (sphere,) = markers.markers
    assert (sphere.pose.position.z, sphere.scale.x) == (0.08, 0.004)


def test_moving_target_follows_sim_time(spawn, ros_env, wait_line, ctx):
    from geometry_msgs.msg import PointStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    proc = spawn(
        [
            *PLANNER,
            '-p', 'use_sim_time:=true',
            '-p', 'path:=none',
            '-p', 'target_m:=[0.0, 0.01, 0.085]',
            '-p', 'target_motion:=table3_case1',
            '-p', 'target_update_period_s:=0.5',
        ],
        env=ros_env,
        stderr=subprocess.STDOUT,
    )  # fmt: skip
    wait_line(proc, '[INFO]')
    node = Node('clock_source', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    targets: list = []
    node.create_subscription(PointStamped, '/needle/target', targets.append, _latched())
    clock = node.create_publisher(
        Clock, '/clock', QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    )
    try:
        _spin_until(executor, lambda: node.count_subscribers('/clock') >= 1)
        assert not targets  # with sim time the plan waits for simulated time to start

        def first_clock() -> bool:
            clock.publish(Clock())  # t = 0
            executor.spin_once(timeout_sec=0.05)
            return len(targets) >= 1

        _spin_until(executor, first_clock)  # the one at start, t = 0
        # sim time 8 s .. 10 s in 50 ms steps: the 0.5 s sim-time timer re-publishes
        for k in range(41):
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = divmod(8_000_000_000 + k * 50_000_000, 10**9)
            clock.publish(msg)
            executor.spin_once(timeout_sec=0.01)
        _spin_until(executor, lambda: len(targets) >= 3, timeout=5.0)
    finally:
        executor.shutdown()
        node.destroy_node()
    first = targets[0]
    assert stamp_to_ns(first.header.stamp.sec, first.header.stamp.nanosec) == 0
    assert first.point.y == pytest.approx(0.01, abs=1e-15)  # no displacement before the push
    plan = build_plan(
        {'path': 'none', 'target_m': [0.0, 0.01, 0.085], 'target_motion': 'table3_case1'}
    )
    later = targets[1:]
    assert len(later) >= 2
    for msg in later:
        t_ns = stamp_to_ns(msg.header.stamp.sec, msg.header.stamp.nanosec)
        assert 8_000_000_000 <= t_ns <= 10_000_000_000
        expected = plan.target_at(t_ns * 1e-9)
        assert (msg.point.x, msg.point.y, msg.point.z) == tuple(expected)
        assert msg.point.y < 0.01 - 1e-4  # pushed towards -y by then (Rucker Table III)


def test_infeasible_plan_exits_with_code_2(spawn, ros_env):
    proc = spawn(
        [*PLANNER, '-p', 'path:=obstacle', '-p', 'k_min_per_m:=0.1'],
        env=ros_env,
        stderr=subprocess.STDOUT,
    )
    out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 2
    assert "bad parameters: path 'obstacle': obstacle clearance" in out
    assert 'plan published' not in out
