"""needle_plant.graph_node: a node's topics, their types and QoS come from the graph table."""

from __future__ import annotations

import pytest

from needle_plant import topics
from needle_plant.graph_node import GraphNode, message_class
from rclpy.qos import DurabilityPolicy, HistoryPolicy


def test_every_type_of_the_table_is_a_message_class() -> None:
    for t in topics.TOPICS:
        package, _, name = t.type.split('/')
        cls = message_class(t.type)
        assert cls.__name__ == name and cls.__module__.startswith(f'{package}.msg'), t


def test_a_node_publishes_what_the_table_gives_it_and_nothing_else(ctx) -> None:
    node = GraphNode('needle_planner', context=ctx)
    try:
        path = node.publisher('/needle/desired_path')
        assert path.topic_name == '/needle/desired_path'
        assert path.msg_type is message_class('nav_msgs/msg/Path')
        assert path.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL  # latched
        clock = node.subscribe('/clock', lambda msg: None)
        assert clock.qos_profile.history == HistoryPolicy.KEEP_LAST
        assert clock.qos_profile.depth == topics.QOS['clock']['sub']['depth']
        assert node.drops.transport_drops() == {}  # the subscription reports through drops
        with pytest.raises(
            ValueError,
            match=r'needle_planner is not a publisher of /needle/joint_commands in the graph '
            r'table \(publishers: needle_controller\)',
        ):
            node.publisher('/needle/joint_commands')
    finally:
        node.destroy_node()
