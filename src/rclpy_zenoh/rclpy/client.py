"""rclpy.client.Client: Zenoh gets matched to futures by the echoed sequence number."""

from __future__ import annotations

import itertools
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import zenoh

from rclpy.impl import endpoint as ep
from rclpy.impl.executable import NOTHING, Executable
from rclpy.qos import QoSProfile
from rclpy.task import Future
from rclpy_zenoh import typesupport, wire

if TYPE_CHECKING:
    from rclpy.callback_groups import CallbackGroup
    from rclpy.node import Node

__all__ = ['Client']

# rmw_zenoh waits "forever" for a service reply; a day is forever enough.
SERVICE_QUERY_TIMEOUT_S = 24 * 3600.0
# Client.wait_for_service polls the graph this often (as rclpy).
WAIT_FOR_SERVICE_PERIOD_S = 0.25


class Client(ep.Endpoint, Executable):
    """Calls `srv_type` on `srv_name`.

    Responses complete their futures inside the executor that spins the node (done
    callbacks are scheduled there, as in rclpy). `call()` blocks until the future is done:
    as in rclpy, some executor must spin the node in another thread, otherwise it would wait
    forever; a node that is in no executor has its futures completed on the Zenoh thread, so
    `call()` also works on a node nobody spins.
    """

    def __init__(
        self,
        node: Node,
        srv_type: Any,
        srv_name: str,
        qos_profile: QoSProfile,
        callback_group: CallbackGroup,
    ) -> None:
        self.srv_type = srv_type
        self.qos_profile = qos_profile
        self.callback_group = callback_group
        self._seq = itertools.count(1)
        self._pending: dict[int, Future] = {}
        self._pending_lock = threading.Lock()
        self._responses: deque[tuple[Future, Any]] = deque()
        self._wake: Callable[[], None] = _noop
        self._init_endpoint(node, wire.KIND_SERVICE_CLIENT, srv_name, srv_type, qos_profile)
        # Replies run on the Zenoh thread that receives them (no extra Python thread per call).
        self._reply_handler = zenoh.handlers.Callback(self._on_reply, indirect=False)
        # A client has no Zenoh entity of its own (each call is a get); the token is enough.
        self._declare_token()

    @property
    def service_name(self) -> str:
        """Fully qualified service name."""
        return self._fqn

    @property
    def handle(self) -> Client:
        """Compatibility shim for rclpy's C handle."""
        return self

    def call_async(self, request: Any) -> Future:
        """Send `request`; the Future completes with the response.

        Raises:
            TypeError: `request` is not a `srv_type.Request`.
        """
        if not isinstance(request, self.srv_type.Request):
            raise TypeError(f'Expected {self.srv_type.Request}, got {type(request)}')
        if self._destroyed:
            from rclpy.exceptions import InvalidHandle

            raise InvalidHandle('cannot use a destroyed client')
        seq = next(self._seq)
        future = Future()
        with self._pending_lock:
            self._pending[seq] = future
        self._session.get(
            self._keyexpr,
            self._reply_handler,
            payload=typesupport.serialize(request),
            attachment=wire.pack_attachment(seq, time.time_ns(), self._gid),
            target=zenoh.QueryTarget.ALL_COMPLETE,
            consolidation=zenoh.ConsolidationMode.NONE,
            timeout=SERVICE_QUERY_TIMEOUT_S,
        )
        return future

    def call(self, request: Any, timeout_sec: float | None = None) -> Any:
        """Send `request` and block for the response.

        Needs an executor spinning this node in another thread when the node is in one.

        Raises:
            TimeoutError: no response within timeout_sec.
        """
        event = threading.Event()
        future = self.call_async(request)
        future.add_done_callback(lambda _f: event.set())
        if not future.done() and not event.wait(timeout_sec):
            self.remove_pending_request(future)
            raise TimeoutError()
        if future.exception() is not None:
            raise future.exception()  # type: ignore[misc]
        return future.result()

    def remove_pending_request(self, future: Future) -> None:
        """Forget a pending request (its late response is then ignored)."""
        with self._pending_lock:
            for seq, pending in list(self._pending.items()):
                if pending is future:
                    del self._pending[seq]

    def service_is_ready(self) -> bool:
        """True when a server for this service is in the graph."""
        return bool(self._node.context._graph().service_servers(self._fqn))

    def wait_for_service(self, timeout_sec: float | None = None) -> bool:
        """Wait until a server is available (polls the graph every 0.25 s); False on timeout."""
        graph = self._node.context._graph()
        context = self._node.context
        deadline = None if timeout_sec is None else time.monotonic() + timeout_sec
        while context.ok():
            if self.service_is_ready():
                return True
            step = WAIT_FOR_SERVICE_PERIOD_S
            if deadline is not None:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    break
                step = min(step, remaining)
            graph.wait_for(self.service_is_ready, step)
        return self.service_is_ready()

    def destroy(self) -> None:
        """Undeclare the client (prefer Node.destroy_client)."""
        self._undeclare_endpoint()
        with self._pending_lock:
            self._pending.clear()

    # Zenoh thread
    def _on_reply(self, reply: zenoh.Reply) -> None:
        sample = reply.ok
        if sample is None or self._destroyed:
            return
        attachment = sample.attachment
        try:
            seq, _ts, _gid = wire.unpack_attachment(
                attachment.to_bytes() if attachment is not None else None
            )
        except wire.WireError:
            return
        with self._pending_lock:
            future = self._pending.pop(seq, None)
        if future is None:
            return
        try:
            response = typesupport.deserialize(sample.payload.to_bytes(), self.srv_type.Response)
        except Exception as err:
            response, error = None, err
        else:
            error = None
        if self._node.executor is None:
            self._complete(future, response, error)
        else:
            self._responses.append((future, (response, error)))
            self._wake()

    @staticmethod
    def _complete(future: Future, response: Any, error: BaseException | None) -> None:
        if future.done():
            return
        if error is not None:
            future.set_exception(error)
        else:
            future.set_result(response)

    # Executable protocol
    def _ready(self) -> bool:
        return bool(self._responses)

    def _take(self) -> Any:
        try:
            return self._responses.popleft()
        except IndexError:
            return NOTHING

    def _run(self, work: Any) -> Any:
        future, (response, error) = work
        future._set_executor(self._node.executor)
        self._complete(future, response, error)
        return None


def _noop() -> None:
    pass
