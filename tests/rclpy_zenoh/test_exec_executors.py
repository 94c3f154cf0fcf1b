"""Executors: callback groups, MultiThreadedExecutor with two nodes, tasks and futures."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

import rclpy
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.context import Context
from rclpy.executors import (
    ExternalShutdownException,
    MultiThreadedExecutor,
    SingleThreadedExecutor,
)
from rclpy.node import Node
from rclpy.task import Future

WAIT_S = 10.0


@pytest.fixture
def ctx(ros_env: dict[str, str]) -> Iterator[Context]:
    """An initialised private context, shut down afterwards."""
    context = Context()
    rclpy.init(context=context, args=[])
    yield context
    context.try_shutdown()


def _overlap_of(group_factory, ctx: Context) -> int:
    """Max number of concurrently running 0.2 s timer callbacks of two timers in one group."""
    node = Node('overlap', context=ctx)
    group = group_factory()
    running = [0]
    peak = [0]
    lock = threading.Lock()
    calls = [0]

    def slow() -> None:
        with lock:
            running[0] += 1
            peak[0] = max(peak[0], running[0])
        time.sleep(0.2)
        with lock:
            running[0] -= 1
            calls[0] += 1

    node.create_timer(0.01, slow, callback_group=group)
    node.create_timer(0.01, slow, callback_group=group)
    executor = MultiThreadedExecutor(num_threads=4, context=ctx)
    executor.add_node(node)
    deadline = time.monotonic() + WAIT_S
    while calls[0] < 4 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    executor.shutdown(timeout_sec=WAIT_S)
    node.destroy_node()
    assert calls[0] >= 4
    return peak[0]


def test_exec_mutually_exclusive_group_serialises(ctx) -> None:
    assert _overlap_of(MutuallyExclusiveCallbackGroup, ctx) == 1


def test_exec_reentrant_group_runs_in_parallel(ctx) -> None:
    assert _overlap_of(ReentrantCallbackGroup, ctx) >= 2


def test_exec_two_nodes_in_one_multithreaded_executor(ctx) -> None:
    from std_msgs.msg import Int32

    ping = Node('ping', context=ctx)
    pong = Node('pong', context=ctx)
    pub = ping.create_publisher(Int32, 'counter', 10)
    echo = pong.create_publisher(Int32, 'echo', 10)
    got: list[int] = []
    pong.create_subscription(Int32, 'counter', lambda m: echo.publish(Int32(data=m.data * 2)), 10)
    ping.create_subscription(Int32, 'echo', lambda m: got.append(m.data), 10)
    executor = MultiThreadedExecutor(num_threads=2, context=ctx)
    assert executor.add_node(ping) and executor.add_node(pong)
    assert not executor.add_node(ping)
    assert set(executor.get_nodes()) == {ping, pong}
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    deadline = time.monotonic() + WAIT_S
    while ping.count_subscribers('/counter') < 1 and time.monotonic() < deadline:
        time.sleep(0.02)
    for i in range(5):
        pub.publish(Int32(data=i))
    while len(got) < 5 and time.monotonic() < deadline:
        time.sleep(0.02)
    executor.shutdown()
    spinner.join(timeout=WAIT_S)
    assert sorted(got) == [0, 2, 4, 6, 8]
    assert not spinner.is_alive()
    ping.destroy_node()
    pong.destroy_node()


def test_exec_callback_exception_propagates_from_spin_once(ctx) -> None:
    node = Node('raiser', context=ctx)

    def boom() -> None:
        raise RuntimeError('boom from timer')

    node.create_timer(0.01, boom)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    with pytest.raises(RuntimeError, match='boom from timer'):
        executor.spin_once(timeout_sec=WAIT_S)
    node.destroy_node()


def test_exec_tasks_await_futures(ctx) -> None:
    executor = SingleThreadedExecutor(context=ctx)
    gate = Future()

    async def waiter() -> int:
        value = await gate
        return value + 1

    task = executor.create_task(waiter)
    executor.spin_once(timeout_sec=0)
    assert not task.done()
    threading.Timer(0.05, gate.set_result, args=(41,)).start()
    executor.spin_until_future_complete(task, timeout_sec=WAIT_S)
    assert task.done() and task.result() == 42


def test_exec_spin_until_future_complete_times_out(ctx) -> None:
    executor = SingleThreadedExecutor(context=ctx)
    start = time.monotonic()
    executor.spin_until_future_complete(Future(), timeout_sec=0.2)
    assert 0.15 <= time.monotonic() - start < 2.0


def test_exec_spin_once_zero_timeout_does_not_wait(ctx) -> None:
    node = Node('idle', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    start = time.monotonic()
    executor.spin_once(timeout_sec=0)
    assert time.monotonic() - start < 0.1
    node.destroy_node()


def test_exec_external_shutdown_raises_from_spin(ctx) -> None:
    node = Node('spinner', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    threading.Timer(0.1, ctx.shutdown).start()
    with pytest.raises(ExternalShutdownException):
        executor.spin()
    assert not ctx.ok()


def test_exec_future_done_callbacks() -> None:
    future = Future()
    seen: list = []
    future.add_done_callback(lambda f: seen.append(f.result()))
    assert not future.done()
    future.set_result(3)
    assert future.done() and seen == [3]
    failing = Future()
    failing.set_exception(ValueError('bad'))
    assert isinstance(failing.exception(), ValueError)
    with pytest.raises(ValueError, match='bad'):
        failing.result()
    cancelled = Future()
    cancelled.cancel()
    assert cancelled.cancelled() and cancelled.done()


def test_exec_init_shutdown_errors() -> None:
    context = Context()
    assert not rclpy.ok(context=context)
    with pytest.raises(RuntimeError):
        rclpy.shutdown(context=context)
    rclpy.try_shutdown(context=context)  # not initialised: silently nothing
    with pytest.raises(TypeError):
        rclpy.init([])  # keyword-only
