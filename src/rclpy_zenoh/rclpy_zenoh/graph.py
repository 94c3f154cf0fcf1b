"""The ROS graph as seen through rmw_zenoh liveliness tokens.

A :class:`GraphCache` declares a liveliness subscriber on ``@ros2_lv/<domain>/**`` (with
history, so tokens that already exist arrive as puts) and then runs a liveliness get on the
same key, as rmw_zenoh's graph cache does. Put samples add tokens, delete samples (a token
undeclared, or its process gone: its session's lease expired) remove them. All queries
return snapshots and are safe from any thread; listeners run on zenoh's callback thread.

Note: a fresh peer session learns about tokens only after its router link propagated them,
so right after opening, the graph may still be filling up; use :meth:`GraphCache.wait_for`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import zenoh

from rclpy_zenoh.wire import (
    ENTITY_KINDS,
    KIND_PUBLISHER,
    KIND_SERVICE_CLIENT,
    KIND_SERVICE_SERVER,
    KIND_SUBSCRIPTION,
    EntityToken,
    NodeToken,
    WireError,
    liveliness_domain_keyexpr,
    parse_token,
)

__all__ = ['GraphCache']

_log = logging.getLogger(__name__)

# Upper bound for the initial liveliness get (it normally returns in milliseconds).
INITIAL_GET_TIMEOUT_S = 5.0
_TOPIC_KINDS = (KIND_PUBLISHER, KIND_SUBSCRIPTION)
_SERVICE_KINDS = (KIND_SERVICE_SERVER, KIND_SERVICE_CLIENT)


class GraphCache:
    """Thread-safe cache of the nodes, topics and services of one ROS domain."""

    def __init__(self, session: zenoh.Session, domain_id: int) -> None:
        """Subscribe to the domain's liveliness tokens, then fetch the existing ones."""
        self._session = session
        self._domain_id = int(domain_id)
        self._keyexpr = liveliness_domain_keyexpr(self._domain_id)
        self._cond = threading.Condition(threading.RLock())
        self._tokens: dict[str, NodeToken | EntityToken] = {}
        self._deleted_during_get: set[str] | None = set()
        self._listeners: list[Callable[[], None]] = []
        self._closed = False
        self._subscriber = session.liveliness().declare_subscriber(
            self._keyexpr, self._on_sample, history=True
        )
        self._initial_get()

    # --- updates -------------------------------------------------------------------------

    def _initial_get(self) -> None:
        try:
            replies = self._session.liveliness().get(self._keyexpr, timeout=INITIAL_GET_TIMEOUT_S)
            for reply in replies:
                sample = reply.ok
                if sample is None:
                    continue
                key = str(sample.key_expr)
                with self._cond:
                    # A delete seen meanwhile means the reply is stale.
                    if self._deleted_during_get and key in self._deleted_during_get:
                        continue
                self._apply(key, present=True)
        finally:
            with self._cond:
                self._deleted_during_get = None

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        present = sample.kind == zenoh.SampleKind.PUT
        if not present:
            with self._cond:
                if self._deleted_during_get is not None:
                    self._deleted_during_get.add(key)
        self._apply(key, present=present)

    def _apply(self, key: str, *, present: bool) -> None:
        with self._cond:
            if self._closed:
                return
            if present:
                if key in self._tokens:
                    return
                try:
                    token = parse_token(key)
                except WireError as err:
                    _log.debug('ignoring liveliness token %r: %s', key, err)
                    return
                if token.domain_id != self._domain_id:
                    return
                self._tokens[key] = token
            elif self._tokens.pop(key, None) is None:
                return
            listeners = list(self._listeners)
            self._cond.notify_all()
        for listener in listeners:
            try:
                listener()
            except Exception:  # a listener bug must not stop graph updates
                _log.exception('graph listener %r failed', listener)

    # --- listeners and waiting -----------------------------------------------------------

    def add_listener(self, callback: Callable[[], None]) -> None:
        """Call `callback()` (no arguments, on a zenoh thread) after every graph change."""
        with self._cond:
            self._listeners.append(callback)

    def remove_listener(self, callback: Callable[[], None]) -> None:
        """Remove a listener added with :meth:`add_listener` (no error when absent)."""
        with self._cond:
            if callback in self._listeners:
                self._listeners.remove(callback)

    def wait_for(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Wait until `predicate()` is true (re-checked on every change); False on timeout."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        with self._cond:
            while True:
                if predicate():
                    return True
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self._closed:
                    return False
                self._cond.wait(remaining)

    def close(self) -> None:
        """Undeclare the liveliness subscriber; queries then return an empty graph."""
        with self._cond:
            if self._closed:
                return
            self._closed = True
            self._tokens.clear()
            self._listeners.clear()
            self._cond.notify_all()
        try:
            self._subscriber.undeclare()
        except Exception as err:  # the session may already be closed
            _log.debug('liveliness subscriber undeclare failed: %s', err)

    @property
    def domain_id(self) -> int:
        """The ROS domain this cache watches."""
        return self._domain_id

    # --- queries -------------------------------------------------------------------------

    def tokens(self) -> list[NodeToken | EntityToken]:
        """Snapshot of every known token."""
        with self._cond:
            return list(self._tokens.values())

    def _entities(self, kinds: tuple[str, ...], name: str | None = None) -> list[EntityToken]:
        with self._cond:
            found = [
                t
                for t in self._tokens.values()
                if isinstance(t, EntityToken)
                and t.kind in kinds
                and (name is None or t.name == name)
            ]
        return sorted(found, key=lambda t: (t.node_fqn, t.zid, t.nid, t.eid))

    def nodes(self) -> list[tuple[str, str, str]]:
        """(name, namespace, enclave) of every node, sorted by namespace then name."""
        with self._cond:
            found = [
                (t.name, t.namespace, t.enclave)
                for t in self._tokens.values()
                if isinstance(t, NodeToken)
            ]
        return sorted(found, key=lambda n: (n[1], n[0], n[2]))

    def _names_and_types(self, kinds: tuple[str, ...]) -> list[tuple[str, list[str]]]:
        table: dict[str, set[str]] = {}
        for token in self._entities(kinds):
            table.setdefault(token.name, set()).add(token.type_name)
        return [(name, sorted(types)) for name, types in sorted(table.items())]

    def topic_names_and_types(self, include_services: bool = False) -> list[tuple[str, list[str]]]:
        """[(topic fqn, sorted demangled types)] from publishers and subscriptions.

        With `include_services`, service servers and clients are listed too.
        """
        kinds = ENTITY_KINDS if include_services else _TOPIC_KINDS
        return self._names_and_types(kinds)

    def service_names_and_types(self) -> list[tuple[str, list[str]]]:
        """[(service fqn, sorted demangled types)] from service servers and clients."""
        return self._names_and_types(_SERVICE_KINDS)

    def publishers(self, topic_fqn: str) -> list[EntityToken]:
        """Publisher tokens on `topic_fqn`."""
        return self._entities((KIND_PUBLISHER,), topic_fqn)

    def subscriptions(self, topic_fqn: str) -> list[EntityToken]:
        """Subscription tokens on `topic_fqn`."""
        return self._entities((KIND_SUBSCRIPTION,), topic_fqn)

    def service_servers(self, name: str) -> list[EntityToken]:
        """Service server tokens for service `name`."""
        return self._entities((KIND_SERVICE_SERVER,), name)

    def service_clients(self, name: str) -> list[EntityToken]:
        """Service client tokens for service `name`."""
        return self._entities((KIND_SERVICE_CLIENT,), name)

    def count_publishers(self, topic_fqn: str) -> int:
        """Number of publishers on `topic_fqn`."""
        return len(self.publishers(topic_fqn))

    def count_subscribers(self, topic_fqn: str) -> int:
        """Number of subscriptions on `topic_fqn`."""
        return len(self.subscriptions(topic_fqn))

    def node_endpoints(self, name: str, namespace: str) -> dict[str, list[EntityToken]]:
        """Entities of the node(s) named `namespace`/`name`, keyed by kind (MP, MS, SS, SC)."""
        result: dict[str, list[EntityToken]] = {kind: [] for kind in ENTITY_KINDS}
        namespace = namespace or '/'
        for token in self._entities(ENTITY_KINDS):
            if token.node_name == name and (token.namespace or '/') == namespace:
                result[token.kind].append(token)
        return result

    def has_node(self, name: str, namespace: str) -> bool:
        """True when a node `namespace`/`name` is in the graph."""
        namespace = namespace or '/'
        return any(n == name and (ns or '/') == namespace for n, ns, _ in self.nodes())
