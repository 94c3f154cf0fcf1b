"""Raw-zenoh interop at the wire level: rosbags CDR payloads with rmw_zenoh attachments.

What an rmw_zenoh subscriber would receive is checked byte for byte: the data key built by
wire.topic_keyexpr, the CDR body from rosbags' serialize_cdr, and the 33-byte attachment.
"""

from __future__ import annotations

import queue
import subprocess

import numpy as np
import pytest
import zenoh
from rosbags.typesys import Stores, get_typestore

from rclpy_zenoh import wire
from rclpy_zenoh.session import session_config

WAIT_S = 10.0
POSE = 'geometry_msgs/msg/PoseStamped'


@pytest.fixture(scope='module')
def store():
    return get_typestore(Stores.ROS2_JAZZY)


def _pose(store, x: float):
    t = store.types
    return t[POSE](
        header=t['std_msgs/msg/Header'](
            stamp=t['builtin_interfaces/msg/Time'](sec=12, nanosec=345), frame_id='needle_tip'
        ),
        pose=t['geometry_msgs/msg/Pose'](
            position=t['geometry_msgs/msg/Point'](x=x, y=-0.25, z=0.125),
            orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
        ),
    )


def _key_and_gid(store, domain: int, topic: str) -> tuple[str, bytes]:
    dds = wire.dds_type_name_from_type_name(POSE)
    type_hash = store.hash_rihs01(POSE)
    key = wire.topic_keyexpr(domain, topic, dds, type_hash)
    token = wire.entity_token(
        domain, 'c0ffee', 0, 1, 'MP', '/', '/', 'raw_pub', topic, dds, type_hash, wire.qos_chunk()
    )
    return key, wire.gid_from_key(token)


def test_cdr_sample_from_another_process_arrives_intact(ros_env, store, spawn, fixture_script):
    domain = int(ros_env['ROS_DOMAIN_ID'])
    key, gid = _key_and_gid(store, domain, '/needle/tip_pose')
    payload = store.serialize_cdr(_pose(store, 0.0375), POSE)
    assert bytes(payload[:4]) == b'\x00\x01\x00\x00'  # XCDR1 little-endian header
    attachment = wire.pack_attachment(1, 1_700_000_000_000_000_000, gid)

    received: queue.Queue[zenoh.Sample] = queue.Queue()
    session = zenoh.open(session_config())
    try:
        _sub = session.declare_subscriber(key, received.put)
        spawn(
            [
                fixture_script('wire_raw_peer.py'),
                'pub',
                key,
                bytes(payload).hex(),
                attachment.hex(),
            ],
            env=ros_env,
        )
        sample = received.get(timeout=WAIT_S)
    finally:
        session.close()
    assert str(sample.key_expr) == key
    msg = store.deserialize_cdr(bytes(sample.payload), POSE)
    assert msg.header.frame_id == 'needle_tip'
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 345)
    np.testing.assert_allclose(
        [msg.pose.position.x, msg.pose.position.y, msg.pose.position.z],
        [0.0375, -0.25, 0.125],
        rtol=0,
        atol=0,
    )
    assert wire.unpack_attachment(sample.attachment) == (1, 1_700_000_000_000_000_000, gid)


def test_sequence_numbers_and_gid_reach_another_process(
    ros_env, store, spawn, fixture_script, read_line
):
    domain = int(ros_env['ROS_DOMAIN_ID'])
    key, gid = _key_and_gid(store, domain, '/wire/interop')
    sub = spawn([fixture_script('wire_raw_peer.py'), 'sub', key], env=ros_env)
    assert read_line(sub) == 'READY'
    payload = bytes(store.serialize_cdr(_pose(store, 1.5), POSE))
    session = zenoh.open(session_config())
    try:
        pub = session.declare_publisher(key)
        for seq in range(1, 200):  # until the subscriber's route is in place (bounded)
            pub.put(payload, attachment=wire.pack_attachment(seq, wire.now_ns(), gid))
            try:
                sub.wait(timeout=0.05)
                break
            except subprocess.TimeoutExpired:  # not received yet
                continue
        got = read_line(sub)
    finally:
        session.close()
    tag, payload_hex, attachment_hex = got.split()
    assert tag == 'GOT'
    assert bytes.fromhex(payload_hex) == payload
    seq, ts_ns, gid_rx = wire.unpack_attachment(bytes.fromhex(attachment_hex))
    assert seq >= 1
    assert ts_ns > 1_600_000_000 * 10**9
    assert gid_rx == gid
