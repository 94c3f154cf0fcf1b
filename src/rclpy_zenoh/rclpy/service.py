"""rclpy.service.Service: a complete Zenoh queryable answering `callback(request, response)`."""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import zenoh

from rclpy.impl import endpoint as ep
from rclpy.impl.executable import NOTHING, Executable
from rclpy.qos import QoSProfile
from rclpy_zenoh import typesupport, wire

if TYPE_CHECKING:
    from rclpy.callback_groups import CallbackGroup
    from rclpy.node import Node

__all__ = ['Service']


class Service(ep.Endpoint, Executable):
    """Serves `srv_type` on `srv_name`; queries are queued and answered inside spin*.

    The reply carries the CDR response and an attachment echoing the request's sequence
    number and client GID with a fresh timestamp (rmw_zenoh).
    """

    def __init__(
        self,
        node: Node,
        srv_type: Any,
        srv_name: str,
        callback: Callable[[Any, Any], Any],
        callback_group: CallbackGroup,
        qos_profile: QoSProfile,
    ) -> None:
        self.srv_type = srv_type
        self.callback = callback
        self.callback_group = callback_group
        self.qos_profile = qos_profile
        self._queries: deque[zenoh.Query] = deque()
        self._wake: Callable[[], None] = _noop
        self.malformed_count = 0
        self._init_endpoint(node, wire.KIND_SERVICE_SERVER, srv_name, srv_type, qos_profile)
        self._zenoh_entity = self._session.declare_queryable(
            self._keyexpr, zenoh.handlers.Callback(self._on_query, indirect=False), complete=True
        )
        self._declare_token()

    def _on_query(self, query: zenoh.Query) -> None:
        if self._destroyed:
            return
        self._queries.append(query)
        self._wake()

    @property
    def service_name(self) -> str:
        """Fully qualified service name."""
        return self._fqn

    @property
    def handle(self) -> Service:
        """Compatibility shim for rclpy's C handle."""
        return self

    def destroy(self) -> None:
        """Undeclare the service (prefer Node.destroy_service)."""
        self._undeclare_endpoint()
        while self._queries:
            self._queries.popleft().drop()

    # Executable protocol
    def _ready(self) -> bool:
        return bool(self._queries)

    def _take(self) -> Any:
        try:
            return self._queries.popleft()
        except IndexError:
            return NOTHING

    def _run(self, query: zenoh.Query) -> Any:
        try:
            attachment = query.attachment
            seq, _ts, client_gid = wire.unpack_attachment(
                attachment.to_bytes() if attachment is not None else None
            )
            payload = query.payload
            request = typesupport.deserialize(
                payload.to_bytes() if payload is not None else b'', self.srv_type.Request
            )
        except Exception as err:
            self.malformed_count += 1
            self._node.get_logger().warning(
                f'dropped a malformed request on {self._fqn}: {err}', throttle_duration_sec=5.0
            )
            query.drop()
            return None
        try:
            response = self.callback(request, self.srv_type.Response())
            if not isinstance(response, self.srv_type.Response):
                raise TypeError(f'Expected {self.srv_type.Response}, got {type(response)}')
            query.reply(
                self._keyexpr,
                typesupport.serialize(response),
                attachment=wire.pack_attachment(seq, time.time_ns(), client_gid),
            )
        finally:
            query.drop()
        return None


def _noop() -> None:
    pass
