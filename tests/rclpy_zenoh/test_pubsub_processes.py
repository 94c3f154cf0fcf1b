"""Publish/subscribe between a talker process and an in-process rclpy node over Zenoh."""

from __future__ import annotations

import time

import pytest

from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy_zenoh import typesupport

WAIT_S = 10.0


def spin_until(executor: SingleThreadedExecutor, predicate, timeout: float = WAIT_S) -> bool:
    """Spin until predicate() or timeout; returns predicate()."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return predicate()


@pytest.mark.parametrize('kind', ['string', 'image', 'path'])
def test_pubsub_types_from_another_process(ctx, ros_env, spawn, fixture_script, kind) -> None:
    from nav_msgs.msg import Path
    from sensor_msgs.msg import Image
    from std_msgs.msg import String

    types = {'string': String, 'image': Image, 'path': Path}
    node = Node('listener', context=ctx)
    got: list = []
    node.create_subscription(types[kind], f'/test/{kind}', got.append, QoSProfile(depth=50))
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    assert spin_until(executor, lambda: node.count_subscribers(f'/test/{kind}') == 1)
    talker = spawn([fixture_script('node_talker.py'), kind, '5'], env=ros_env)
    assert spin_until(executor, lambda: len(got) == 5), f'received {len(got)} of 5'
    if kind == 'string':
        assert [m.data for m in got] == [f'hello {i}' for i in range(5)]
    elif kind == 'image':
        assert all(m.width == 256 and m.height == 256 and m.encoding == 'mono8' for m in got)
        assert [bytes(m.data[:1])[0] for m in got] == [0, 1, 2, 3, 4]
        assert all(len(m.data) == 256 * 256 for m in got)
        assert [m.header.frame_id for m in got] == [f'cam{i}' for i in range(5)]
    else:
        assert [len(m.poses) for m in got] == [1, 2, 3, 4, 5]
        assert got[-1].poses[4].pose.position.x == 4.0
    assert talker.poll() is None
    node.destroy_node()


def test_pubsub_raw_and_message_info(ctx, ros_env, spawn, fixture_script) -> None:
    from std_msgs.msg import String

    node = Node('raw_listener', context=ctx)
    raw: list = []
    infos: list = []
    node.create_subscription(String, '/test/string', raw.append, 50, raw=True)
    node.create_subscription(String, '/test/string', lambda m, i: infos.append((m, i)), 50)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    assert spin_until(executor, lambda: node.count_subscribers('/test/string') == 2)
    spawn([fixture_script('node_talker.py'), 'string', '4'], env=ros_env)
    assert spin_until(executor, lambda: len(raw) == 4 and len(infos) == 4)
    assert all(isinstance(r, bytes) for r in raw)
    assert raw[2] == typesupport.serialize(String(data='hello 2'))
    assert [i['publication_sequence_number'] for _m, i in infos] == [1, 2, 3, 4]
    assert [i['reception_sequence_number'] for _m, i in infos] == [1, 2, 3, 4]
    for _m, info in infos:
        assert 0 < info['source_timestamp'] <= info['received_timestamp']
    node.destroy_node()


def test_pubsub_malformed_samples_are_dropped_and_counted(ctx) -> None:
    from std_msgs.msg import String

    node = Node('strict_listener', context=ctx)
    got: list = []
    sub = node.create_subscription(String, '/test/bad', got.append, 10)
    pub = node.create_publisher(String, '/test/bad', 10)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    # Raw zenoh puts on the subscription's key: no attachment, a short one, then bad CDR.
    session = ctx._session
    key = sub._keyexpr
    session.put(key, typesupport.serialize(String(data='no attachment')))
    session.put(key, typesupport.serialize(String(data='short')), attachment=b'\x01\x02')
    pub.publish(b'\x00\x01\x00\x00\xff\xff\xff\x7f')  # valid attachment, length 2^31 string
    pub.publish(String(data='good'))
    assert spin_until(executor, lambda: len(got) == 1 and sub.malformed_count == 3)
    assert got[0].data == 'good'
    node.destroy_node()


def test_pubsub_transient_local_late_joiner(wait_line, ctx, ros_env, spawn, fixture_script) -> None:
    from std_msgs.msg import String

    talker = spawn(
        [fixture_script('node_talker.py'), 'string', '3', '--transient', '--period', '0.01'],
        env=ros_env,
    )
    wait_line(talker, 'PUBLISHED 3')
    node = Node('late_listener', context=ctx)
    got: list = []
    qos = QoSProfile(depth=3, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_subscription(String, '/test/string', got.append, qos)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    assert spin_until(executor, lambda: len(got) == 3), f'late joiner got {len(got)} of 3'
    assert [m.data for m in got] == ['hello 0', 'hello 1', 'hello 2']
    node.destroy_node()


def test_pubsub_publish_type_errors(ctx) -> None:
    from std_msgs.msg import Int32, String

    node = Node('typed', context=ctx)
    pub = node.create_publisher(String, 'typed_topic', 10)
    with pytest.raises(TypeError, match=r'Expected .*String.*, got .*Int32'):
        pub.publish(Int32(data=1))
    with pytest.raises(ValueError):
        node.create_publisher(String, 'x', -1)
    with pytest.raises(TypeError):
        node.create_publisher(String, 'x', 'deep')
    assert pub.topic_name == '/typed_topic'
    node.destroy_node()
