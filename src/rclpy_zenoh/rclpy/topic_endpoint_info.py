"""rclpy.topic_endpoint_info: what get_publishers_info_by_topic returns."""

from __future__ import annotations

from enum import IntEnum
from typing import Any

from rclpy.duration import Duration, Infinite
from rclpy.qos import QoSProfile

__all__ = ['TopicEndpointInfo', 'TopicEndpointTypeEnum']


class TopicEndpointTypeEnum(IntEnum):
    """Kind of a topic endpoint."""

    INVALID = 0
    PUBLISHER = 1
    SUBSCRIPTION = 2


def _duration(pair: tuple[int, int]) -> Duration:
    sec, nsec = pair
    if sec == 0 and nsec == 0:
        return Infinite
    return Duration(seconds=sec, nanoseconds=nsec)


def qos_from_chunk(qos: dict[str, Any]) -> QoSProfile:
    """QoSProfile from a parsed QoS chunk (rclpy_zenoh.wire.parse_qos_chunk)."""
    return QoSProfile(
        history=qos['history'],
        depth=qos['depth'],
        reliability=qos['reliability'],
        durability=qos['durability'],
        lifespan=_duration(qos['lifespan']),
        deadline=_duration(qos['deadline']),
        liveliness=qos['liveliness'],
        liveliness_lease_duration=_duration(qos['lease']),
    )


class TopicEndpointInfo:
    """One publisher or subscription of a topic, as seen in the graph."""

    def __init__(
        self,
        node_name: str = '',
        node_namespace: str = '',
        topic_type: str = '',
        topic_type_hash: str = '',
        endpoint_type: TopicEndpointTypeEnum = TopicEndpointTypeEnum.INVALID,
        endpoint_gid: list[int] | None = None,
        qos_profile: QoSProfile | None = None,
    ) -> None:
        self.node_name = node_name
        self.node_namespace = node_namespace
        self.topic_type = topic_type
        self.topic_type_hash = topic_type_hash
        self.endpoint_type = TopicEndpointTypeEnum(endpoint_type)
        self.endpoint_gid = list(endpoint_gid or [])
        self.qos_profile = qos_profile if qos_profile is not None else QoSProfile(depth=0)

    @classmethod
    def from_token(cls, token: Any) -> TopicEndpointInfo:
        """From a parsed entity token (rclpy_zenoh.wire.EntityToken)."""
        kind = (
            TopicEndpointTypeEnum.PUBLISHER
            if token.kind == 'MP'
            else TopicEndpointTypeEnum.SUBSCRIPTION
        )
        return cls(
            node_name=token.node_name,
            node_namespace=token.namespace,
            topic_type=token.type_name,
            topic_type_hash=token.type_hash,
            endpoint_type=kind,
            endpoint_gid=list(token.gid),
            qos_profile=qos_from_chunk(token.qos),
        )

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TopicEndpointInfo):
            return NotImplemented
        return vars(self) == vars(other)

    def __str__(self) -> str:
        gid = '.'.join(format(x, '02x') for x in self.endpoint_gid)
        q = self.qos_profile
        return '\n'.join(
            [
                f'Node name: {self.node_name}',
                f'Node namespace: {self.node_namespace}',
                f'Topic type: {self.topic_type}',
                f'Topic type hash: {self.topic_type_hash}',
                f'Endpoint type: {self.endpoint_type.name}',
                f'GID: {gid}',
                'QoS profile:',
                f'  Reliability: {q.reliability.name}',
                f'  History (Depth): {q.history.name} ({q.depth})',
                f'  Durability: {q.durability.name}',
                f'  Lifespan: {q.lifespan}',
                f'  Deadline: {q.deadline}',
                f'  Liveliness: {q.liveliness.name}',
                f'  Liveliness lease duration: {q.liveliness_lease_duration}',
            ]
        )
