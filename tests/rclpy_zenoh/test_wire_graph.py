"""GraphCache against tokens declared by other processes and sessions, over the fixture router."""

from __future__ import annotations

import signal
import threading

import pytest
import zenoh

from rclpy_zenoh import wire
from rclpy_zenoh.graph import GraphCache
from rclpy_zenoh.session import session_config

WAIT_S = 10.0
POSE_HASH = 'RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8'
POSE_DDS = 'geometry_msgs::msg::dds_::PoseStamped_'
TRIGGER_DDS = 'std_srvs::srv::dds_::Trigger_'


@pytest.fixture
def session(ros_env):
    s = zenoh.open(session_config())
    yield s
    s.close()


@pytest.fixture
def graph(session, ros_env):
    g = GraphCache(session, int(ros_env['ROS_DOMAIN_ID']))
    yield g
    g.close()


def _tokens(domain: int, zid: str = 'feedc0de', node: str = 'tracker', ns: str = '/needle'):
    qos = wire.qos_chunk(1, 2, 1, 10)
    return {
        'node': wire.node_token(domain, zid, 0, '/', ns, node),
        'pub': wire.entity_token(
            domain, zid, 0, 1, 'MP', '/', ns, node, '/needle/tip_pose', POSE_DDS, POSE_HASH, qos
        ),
        'sub': wire.entity_token(
            domain, zid, 0, 2, 'MS', '/', ns, node, '/needle/cmd', POSE_DDS, POSE_HASH, qos
        ),
        'srv': wire.entity_token(
            domain, zid, 0, 3, 'SS', '/', ns, node, '/needle/reset', TRIGGER_DDS, POSE_HASH, qos
        ),
    }


def test_graph_sees_another_process_and_drops_it_after_sigkill(
    ros_env, session, spawn, fixture_script, read_line
):
    domain = int(ros_env['ROS_DOMAIN_ID'])
    keys = _tokens(domain)
    proc = spawn([fixture_script('wire_raw_peer.py'), 'token', *keys.values()], env=ros_env)
    assert read_line(proc).startswith('READY ')
    # Created after the tokens exist: the initial query must find them.
    graph = GraphCache(session, domain)
    changes = threading.Event()
    graph.add_listener(changes.set)
    try:
        assert graph.wait_for(lambda: graph.count_publishers('/needle/tip_pose') == 1, WAIT_S)
        assert graph.wait_for(lambda: len(graph.tokens()) == 4, WAIT_S)
        assert graph.nodes() == [('tracker', '/needle', '/')]
        assert graph.has_node('tracker', '/needle')
        assert graph.topic_names_and_types() == [
            ('/needle/cmd', ['geometry_msgs/msg/PoseStamped']),
            ('/needle/tip_pose', ['geometry_msgs/msg/PoseStamped']),
        ]
        assert graph.service_names_and_types() == [('/needle/reset', ['std_srvs/srv/Trigger'])]
        assert [n for n, _ in graph.topic_names_and_types(include_services=True)] == [
            '/needle/cmd',
            '/needle/reset',
            '/needle/tip_pose',
        ]
        (pub,) = graph.publishers('/needle/tip_pose')
        assert (pub.node_name, pub.namespace, pub.eid, pub.qos['depth']) == (
            'tracker',
            '/needle',
            1,
            10,
        )
        assert pub.gid == wire.gid_from_key(keys['pub'])
        assert graph.count_subscribers('/needle/cmd') == 1
        assert graph.count_subscribers('/needle/tip_pose') == 0
        assert [t.key for t in graph.service_servers('/needle/reset')] == [keys['srv']]
        assert graph.service_clients('/needle/reset') == []
        endpoints = graph.node_endpoints('tracker', '/needle')
        assert {k: len(v) for k, v in endpoints.items()} == {'MP': 1, 'MS': 1, 'SS': 1, 'SC': 0}
        changes.clear()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=WAIT_S)
        # The router notices the dead link and withdraws the tokens (bounded wait).
        assert graph.wait_for(lambda: not graph.tokens(), WAIT_S)
        assert changes.is_set()
        assert graph.nodes() == []
        assert graph.count_publishers('/needle/tip_pose') == 0
    finally:
        graph.close()


def test_graph_follows_tokens_declared_and_undeclared_later(ros_env, graph):
    domain = int(ros_env['ROS_DOMAIN_ID'])
    other = zenoh.open(session_config())
    try:
        calls = []
        graph.add_listener(lambda: calls.append(1))
        keys = _tokens(domain, zid=str(other.zid()), node='late', ns='/')
        token = other.liveliness().declare_token(keys['pub'])
        assert graph.wait_for(lambda: graph.count_publishers('/needle/tip_pose') == 1, WAIT_S)
        assert calls
        assert graph.node_endpoints('late', '/')['MP'][0].zid == str(other.zid())
        token.undeclare()
        assert graph.wait_for(lambda: graph.count_publishers('/needle/tip_pose') == 0, WAIT_S)
    finally:
        other.close()


def test_graph_ignores_other_domains_and_malformed_tokens(ros_env, session, graph):
    domain = int(ros_env['ROS_DOMAIN_ID'])
    liveliness = session.liveliness()
    other_domain = (domain % 232) + 1
    tokens = [
        liveliness.declare_token(_tokens(other_domain, node='foreign')['node']),
        liveliness.declare_token(f'@ros2_lv/{domain}/zz/0/0/XX/%/%/bad'),
        liveliness.declare_token(_tokens(domain, node='marker', ns='/')['node']),
    ]
    try:
        # Own-session tokens are visible too; the marker arriving shows the others were seen.
        assert graph.wait_for(lambda: graph.has_node('marker', '/'), WAIT_S)
        assert graph.nodes() == [('marker', '/', '/')]
    finally:
        for token in tokens:
            token.undeclare()


def test_wait_for_times_out_and_close_is_idempotent(graph):
    assert graph.wait_for(lambda: False, 0.2) is False
    assert graph.wait_for(lambda: True, 0.0) is True
    graph.close()
    graph.close()
    assert graph.tokens() == []
    assert graph.wait_for(lambda: False, 5.0) is False  # returns at once when closed


def test_a_failing_listener_does_not_stop_updates(ros_env, session, graph):
    def broken() -> None:
        raise RuntimeError('listener bug')

    graph.add_listener(broken)
    token = session.liveliness().declare_token(
        _tokens(int(ros_env['ROS_DOMAIN_ID']), node='n1', ns='/')['node']
    )
    try:
        assert graph.wait_for(lambda: graph.has_node('n1', '/'), WAIT_S)
        graph.remove_listener(broken)
    finally:
        token.undeclare()
    assert graph.wait_for(lambda: not graph.nodes(), WAIT_S)
