"""The base class of the graph's nodes: topics wired from the one graph table.

A node of the graph names a topic and gets its message type and QoS from
:data:`needle_plant.topics.TOPICS` (publishers with the kind's ``pub`` profile, subscriptions
with its ``sub`` profile, their transport drops reported by the node's :class:`DropCounter`),
so no node module repeats a topic's type or builds a QoS profile of its own. Every graph node
has its :class:`DropCounter` (``self.drops``: skipped messages counted, warned about and
reported on /diagnostics); it declares the package's parameter table
(``adapters_node.declare_parameters``), reads the values back and logs the (level, text) lines the
ROS-free cores return.

Import it after :func:`needle_plant.run_node.defer_signals` (it loads rclpy).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from needle_plant import topics
from needle_plant.adapters_node import DropCounter, declare_parameters, log_lines, qos_profile
from rclpy.node import Node

__all__ = ['GraphNode', 'message_class']


def message_class(type_name: str) -> Any:
    """The Python message class of a ROS 2 type name, e.g. ``'sensor_msgs/msg/JointState'``."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


class GraphNode(Node):
    """An rclpy Node whose publishers and subscriptions come from the graph table.

    Args:
        node_name: the node's name in the graph table (``topics.NODES``).
        warn_period_s: least wall time between two warnings of one topic's skipped messages.
        **kwargs: for ``rclpy.node.Node``.
    """

    def __init__(self, node_name: str, *, warn_period_s: float = 2.0, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.graph_name = node_name
        self.drops = DropCounter(self, warn_period_s=warn_period_s)

    def declare(self, table: Mapping[str, tuple[Any, str]], **options: Any) -> dict[str, Any]:
        """Declare the package's parameter table on this node; return the values it got.

        ``adapters_node.declare_parameters(self, table, **options)``: descriptors with the
        descriptions, ``read_only`` unless `tunable`, ranges from `bounds`, and the package's
        `error` for an override rclpy refuses.
        """
        return declare_parameters(self, table, **options)

    def parameter_values(self, names: Iterable[str]) -> dict[str, Any]:
        """The current value of each parameter in `names` (array values as lists, the form the
        packages' validators take)."""
        out: dict[str, Any] = {}
        for name in names:
            value = self.get_parameter(name).value
            out[name] = list(value) if isinstance(value, (tuple, np.ndarray)) else value
        return out

    def publisher(self, topic: str) -> Any:
        """A publisher of `topic` with the type and the QoS kind the graph table gives it.

        Raises:
            ValueError: the table does not list this node as a publisher of `topic`.
        """
        t = topics.by_name(topic)
        if self.graph_name not in t.publishers:
            raise ValueError(
                f'{self.graph_name} is not a publisher of {topic} in the graph table '
                f'(publishers: {", ".join(t.publishers)})'
            )
        return self.create_publisher(message_class(t.type), topic, qos_profile(t.qos, 'pub'))

    def subscribe(self, topic: str, callback: Callable[[Any], None]) -> Any:
        """A subscription to `topic` (type and QoS kind from the graph table) whose transport
        drops ``self.drops`` reports."""
        t = topics.by_name(topic)
        return self.drops.subscribe(
            message_class(t.type), topic, callback, qos_profile(t.qos, 'sub')
        )

    def log(self, lines: Iterable[tuple[str, str]], throttle_s: float = 0.0) -> None:
        """Log the (level, text) lines of a ROS-free core (``adapters_node.log_lines``)."""
        log_lines(self.get_logger(), lines, throttle_s)
