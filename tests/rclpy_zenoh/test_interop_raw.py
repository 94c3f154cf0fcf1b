"""An rclpy_zenoh node and a raw Zenoh session that uses no rclpy_zenoh code at all.

The raw side builds the data key, the 33-byte attachment and the CDR payload from the
documented rmw_zenoh conventions (docs/rmw_zenoh_wire.md) with rosbags and struct only,
the way a real ROS 2 node on rmw_zenoh_cpp would put them on the wire.
"""

from __future__ import annotations

import json
import os
import queue
import struct
import time

import pytest
import xxhash
import zenoh
from rosbags.typesys import Stores, get_typestore

POSE = 'geometry_msgs/msg/PoseStamped'
DDS = 'geometry_msgs::msg::dds_::PoseStamped_'


@pytest.fixture(scope='module')
def store():
    return get_typestore(Stores.ROS2_JAZZY)


def _raw_session(endpoint: str) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5('mode', '"peer"')
    conf.insert_json5('connect/endpoints', json.dumps([endpoint]))
    conf.insert_json5('listen/endpoints', '["tcp/127.0.0.1:0"]')
    conf.insert_json5('scouting/multicast/enabled', 'false')
    return zenoh.open(conf)


def _key(domain: int, topic: str, store) -> str:
    return f'{domain}/{topic.lstrip("/")}/{DDS}/{store.hash_rihs01(POSE)}'


def _pose(store, x: float):
    t = store.types
    return t[POSE](
        header=t['std_msgs/msg/Header'](
            stamp=t['builtin_interfaces/msg/Time'](sec=1, nanosec=2), frame_id='raw'
        ),
        pose=t['geometry_msgs/msg/Pose'](
            position=t['geometry_msgs/msg/Point'](x=x, y=0.0, z=0.0),
            orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
        ),
    )


def test_raw_zenoh_publisher_to_rclpy_subscriber(
    ros_env, zenoh_router, store, spawn, fixture_script, read_line
):
    domain = int(ros_env['ROS_DOMAIN_ID'])
    listener = spawn([fixture_script('interop_listener.py'), '3'], env=ros_env)
    assert read_line(listener, 20.0) == 'ready'
    s = _raw_session(zenoh_router.endpoint)
    try:
        key = _key(domain, '/interop/in', store)
        token = (
            f'@ros2_lv/{domain}/{s.zid()}/0/1/MP/%/%/raw_talker/%interop%in/{DDS}/'
            f'{store.hash_rihs01(POSE)}/::,10:,:,:,,'
        )
        lv = s.liveliness().declare_token(token)
        gid = xxhash.xxh3_128_intdigest(token.encode()).to_bytes(16, 'little')
        pub = s.declare_publisher(key)
        lines: list[str] = []
        deadline = time.monotonic() + 20.0
        seq = 0
        q: queue.Queue[str] = queue.Queue()
        import threading

        threading.Thread(
            target=lambda: [q.put(line.strip()) for line in listener.stdout], daemon=True
        ).start()
        while len(lines) < 3 and time.monotonic() < deadline:
            seq += 1
            payload = bytes(store.serialize_cdr(_pose(store, 0.5 * seq), POSE))
            att = struct.pack('<qqB', seq, time.time_ns(), 0x10) + gid
            assert len(att) == 33
            pub.put(payload, attachment=att)
            try:
                while True:
                    lines.append(q.get(timeout=0.1))
            except queue.Empty:
                pass
        lv.undeclare()
    finally:
        s.close()
    assert len(lines) >= 3, lines
    frame, x, seq_seen = lines[0].split()
    assert frame == 'raw'
    # the listener reports the values and the sequence number the raw side put on the wire
    assert float(x) == pytest.approx(0.5 * int(seq_seen))


def test_rclpy_publisher_to_raw_zenoh_subscriber(
    ros_env, zenoh_router, store, spawn, fixture_script
):
    domain = int(ros_env['ROS_DOMAIN_ID'])
    s = _raw_session(zenoh_router.endpoint)
    got: queue.Queue = queue.Queue()
    try:
        s.declare_subscriber(_key(domain, '/interop/out', store), got.put)
        spawn([fixture_script('interop_talker.py')], env=ros_env)
        samples = [got.get(timeout=20.0) for _ in range(3)]
        tokens = [
            str(r.ok.key_expr)
            for r in s.liveliness().get(f'@ros2_lv/{domain}/**', timeout=5.0)
            if r.ok is not None
        ]
    finally:
        s.close()
    seqs = []
    for sample in samples:
        msg = store.deserialize_cdr(bytes(sample.payload.to_bytes()), POSE)
        assert msg.header.frame_id == 'needle_tip'
        att = sample.attachment.to_bytes()
        assert len(att) == 33 and att[16] == 0x10
        seq, stamp_ns = struct.unpack_from('<qq', att)
        assert abs(stamp_ns - time.time_ns()) < 60e9
        seqs.append((seq, msg.pose.position.x, att[17:]))
    # per-publisher sequence numbers count up from 1 with the message count
    assert all(seq == int(x) for seq, x, _ in seqs)
    # the GID is XXH3-128 of the publisher's liveliness token, which the graph shows
    pub_tokens = [t for t in tokens if '/MP/' in t and '%interop%out' in t]
    assert len(pub_tokens) == 1, tokens
    expected_gid = xxhash.xxh3_128_intdigest(pub_tokens[0].encode()).to_bytes(16, 'little')
    assert seqs[0][2] == expected_gid
    assert os.environ['ROS_DOMAIN_ID'] == str(domain)
