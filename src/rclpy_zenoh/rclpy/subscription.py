"""rclpy.subscription.Subscription and MessageInfo."""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypedDict

import zenoh
import zenoh.ext

from rclpy.impl import endpoint as ep
from rclpy.impl.executable import NOTHING, Executable, positional_arity
from rclpy.qos import QoSProfile
from rclpy_zenoh import typesupport, wire

if TYPE_CHECKING:
    from rclpy.callback_groups import CallbackGroup
    from rclpy.node import Node

__all__ = ['MessageInfo', 'Subscription']

# Seconds between two "dropped a malformed sample" warnings of one subscription.
MALFORMED_WARN_PERIOD_S = 5.0


class MessageInfo(TypedDict):
    """Second argument of a 2-argument subscription callback (as rclpy's dict)."""

    source_timestamp: int
    received_timestamp: int
    publication_sequence_number: int | None
    reception_sequence_number: int | None


class Subscription(ep.Endpoint, Executable):
    """Receives samples on a Zenoh subscriber and hands them to the executor.

    The Zenoh callback only queues (payload, attachment, receive time) and wakes the executor;
    deserialization and the user callback run in spin*. KEEP_LAST keeps the newest `depth`
    samples. A sample with a missing or malformed attachment or bad CDR is dropped and
    counted in `malformed_count` (a warning is logged at most every 5 s); gaps in a
    publisher's sequence numbers are counted in `lost_count`, and samples pushed out of a full
    KEEP_LAST queue (the executor fell behind) in `overflow_count`.
    """

    def __init__(
        self,
        node: Node,
        msg_type: Any,
        topic: str,
        callback: Callable[..., Any],
        callback_group: CallbackGroup,
        qos_profile: QoSProfile,
        *,
        raw: bool = False,
        event_callbacks: Any = None,
        direct: bool = False,
    ) -> None:
        self.msg_type = msg_type
        self.callback = callback
        self.callback_group = callback_group
        self.qos_profile = qos_profile
        self.raw = raw
        self.event_callbacks = event_callbacks
        self._with_info = positional_arity(callback) >= 2
        self._direct = direct
        self._queue: deque[tuple[bytes, bytes | None, int]] = deque(
            maxlen=ep.history_depth(qos_profile)
        )
        self._lock = threading.Lock()
        self._wake: Callable[[], None] = _noop
        self._reception_seq = 0
        self._last_seq: dict[bytes, int] = {}
        self.malformed_count = 0
        self.lost_count = 0
        self.overflow_count = 0
        self._last_warn = 0.0
        self._init_endpoint(node, wire.KIND_SUBSCRIPTION, topic, msg_type, qos_profile)
        if ep.is_transient_local(qos_profile):
            depth = ep.history_depth(qos_profile) or wire.QOS_DEFAULT_DEPTH
            self._zenoh_entity = zenoh.ext.declare_advanced_subscriber(
                self._session,
                self._keyexpr,
                zenoh.handlers.Callback(self._on_sample, indirect=False),
                history=zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=depth),
                subscriber_detection=True,
            )
        else:
            self._zenoh_entity = self._session.declare_subscriber(
                self._keyexpr, zenoh.handlers.Callback(self._on_sample, indirect=False)
            )
        self._declare_token()

    # Zenoh thread: keep it minimal.
    def _on_sample(self, sample: zenoh.Sample) -> None:
        if self._destroyed:
            return
        attachment = sample.attachment
        item = (
            sample.payload.to_bytes(),
            attachment.to_bytes() if attachment is not None else None,
            time.time_ns(),
        )
        if self._direct:
            # Processed here; nothing is queued, so the executor is not woken (a direct
            # callback that makes work, e.g. /clock moving a sim-time timer, wakes it itself).
            self._process(item)
            return
        queue = self._queue
        if queue.maxlen is not None and len(queue) == queue.maxlen:
            self.overflow_count += 1  # KEEP_LAST: the oldest queued sample is replaced
        queue.append(item)
        self._wake()

    @property
    def topic_name(self) -> str:
        """Fully qualified topic name."""
        return self._fqn

    @property
    def topic(self) -> str:
        """Fully qualified topic name (alias of topic_name)."""
        return self._fqn

    @property
    def handle(self) -> Subscription:
        """Compatibility shim for rclpy's C handle."""
        return self

    def get_publisher_count(self) -> int:
        """Number of publishers on this topic in the graph."""
        return self._node.context._graph().count_publishers(self._fqn)

    def destroy(self) -> None:
        """Undeclare the subscription (prefer Node.destroy_subscription)."""
        self._undeclare_endpoint()
        self._queue.clear()

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.destroy()

    # Executable protocol
    def _ready(self) -> bool:
        return bool(self._queue)

    def _take(self) -> Any:
        try:
            return self._queue.popleft()
        except IndexError:
            return NOTHING

    def _run(self, work: Any) -> Any:
        return self._process(work)

    def _drop(self, reason: str) -> None:
        with self._lock:
            self.malformed_count += 1
            now = time.monotonic()
            warn = now - self._last_warn >= MALFORMED_WARN_PERIOD_S
            if warn:
                self._last_warn = now
        if warn:
            self._node.get_logger().warning(
                f'dropped a malformed sample on {self._fqn} ({reason}); '
                f'{self.malformed_count} dropped so far'
            )

    def _process(self, item: tuple[bytes, bytes | None, int]) -> Any:
        payload, attachment, received_ns = item
        try:
            seq, source_ns, gid = wire.unpack_attachment(attachment)
        except wire.WireError as err:
            self._drop(str(err))
            return None
        last = self._last_seq.get(gid)
        if last is not None and seq > last + 1:
            self.lost_count += seq - last - 1
        self._last_seq[gid] = seq
        if self.raw:
            msg: Any = payload
        else:
            try:
                msg = typesupport.deserialize(payload, self.msg_type)
            except Exception as err:
                self._drop(f'bad CDR: {err}')
                return None
        self._reception_seq += 1
        if self._with_info:
            info: MessageInfo = {
                'source_timestamp': source_ns,
                'received_timestamp': received_ns,
                'publication_sequence_number': seq,
                'reception_sequence_number': self._reception_seq,
            }
            return self.callback(msg, info)
        return self.callback(msg)


def _noop() -> None:
    pass
