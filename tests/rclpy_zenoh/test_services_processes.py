"""Services and clients across processes (std_srvs Trigger/SetBool) and parameter services."""

from __future__ import annotations

import threading
import time

import pytest

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

WAIT_S = 10.0


def call(executor: SingleThreadedExecutor, client, request):
    """call_async + spin until done (fails after WAIT_S)."""
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=WAIT_S)
    assert future.done(), 'no response'
    return future.result()


def test_services_trigger_and_setbool(wait_line, ctx, ros_env, spawn, fixture_script) -> None:
    from std_srvs.srv import SetBool, Trigger

    server = spawn([fixture_script('node_service.py')], env=ros_env)
    wait_line(server, 'READY')
    node = Node('caller', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    trigger = node.create_client(Trigger, '/trigger')
    set_flag = node.create_client(SetBool, 'set_flag')
    assert trigger.wait_for_service(timeout_sec=WAIT_S)
    assert set_flag.wait_for_service(timeout_sec=WAIT_S)
    assert [call(executor, trigger, Trigger.Request()).message for _ in range(3)] == [
        'call 1',
        'call 2',
        'call 3',
    ]
    assert call(executor, set_flag, SetBool.Request(data=True)).message == 'was False'
    assert call(executor, set_flag, SetBool.Request(data=False)).message == 'was True'
    # Blocking call() with the executor spinning in another thread, as rclpy requires.
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    assert trigger.call(Trigger.Request(), timeout_sec=WAIT_S).message == 'call 4'
    executor.shutdown()
    spinner.join(timeout=WAIT_S)
    assert not spinner.is_alive()
    with pytest.raises(TypeError, match='Expected'):
        trigger.call_async(SetBool.Request())
    node.destroy_node()


def test_services_wait_for_service_times_out(ctx) -> None:
    from std_srvs.srv import Trigger

    node = Node('lonely', context=ctx)
    client = node.create_client(Trigger, '/nobody_serves_this')
    start = time.monotonic()
    assert client.wait_for_service(timeout_sec=0.3) is False
    assert 0.25 <= time.monotonic() - start < 2.0
    assert not client.service_is_ready()
    node.destroy_node()


def test_services_in_process_call_without_executor(ctx) -> None:
    from std_srvs.srv import Trigger

    server = Node('srv_local', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(server)

    def answer(request, response):
        response.success = True
        response.message = 'local'
        return response

    server.create_service(Trigger, 'local_trigger', answer)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    client_node = Node('cli_local', context=ctx)  # in no executor
    client = client_node.create_client(Trigger, 'local_trigger')
    assert client.wait_for_service(timeout_sec=WAIT_S)
    assert client.call(Trigger.Request(), timeout_sec=WAIT_S).message == 'local'
    executor.shutdown()
    spinner.join(timeout=WAIT_S)
    client_node.destroy_node()
    server.destroy_node()


def test_services_parameter_services_from_another_process(
    wait_line, ctx, ros_env, spawn, fixture_script
) -> None:
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters

    proc = spawn([fixture_script('node_params.py')], env=ros_env)
    wait_line(proc, 'READY')
    node = Node('param_client', context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    lister = node.create_client(ListParameters, '/param_node/list_parameters')
    getter = node.create_client(GetParameters, '/param_node/get_parameters')
    setter = node.create_client(SetParameters, '/param_node/set_parameters')
    for client in (lister, getter, setter):
        assert client.wait_for_service(timeout_sec=WAIT_S)
    names = call(executor, lister, ListParameters.Request()).result.names
    assert sorted(names) == [
        'count',
        'name',
        'rate',
        'start_type_description_service',
        'use_sim_time',
    ]
    values = call(executor, getter, GetParameters.Request(names=['rate', 'name'])).values
    assert values[0].type == ParameterType.PARAMETER_DOUBLE and values[0].double_value == 10.0
    assert values[1].string_value == 'default'

    def set_rate(value: float):
        param = ParameterMsg(
            name='rate',
            value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value),
        )
        return call(executor, setter, SetParameters.Request(parameters=[param])).results[0]

    assert set_rate(-1.0).successful is False
    assert set_rate(-1.0).reason == 'rate must be > 0'
    assert set_rate(25.0).successful is True
    values = call(executor, getter, GetParameters.Request(names=['rate'])).values
    assert values[0].double_value == 25.0
    node.destroy_node()
