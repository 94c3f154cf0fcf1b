"""The rclpy adapters every node of the graph shares, around the ROS-free cores.

- :func:`declare_parameters`: a package's parameter table declared with ``ParameterDescriptor``
  fields (description, ``read_only``, ranges), so ``ros2 param describe`` shows them and rclpy
  itself refuses a set of a read-only one;
- :func:`qos_profile`: the rclpy QoSProfile of a QoS kind of the graph table;
- :class:`DropCounter`: skipped messages counted per topic and reason, warned about
  (throttled) and reported on /diagnostics with the transport's drops;
- :func:`log_lines`: the (level, text) lines a core returns, to a node's logger.

A ``*_node.py`` module (the layout rule: only they touch rclpy), but every rclpy import is
inside a function, so a node module imports it before :func:`needle_plant.run_node.defer_signals`
without loading rclpy.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping
from typing import Any

__all__ = ['DropCounter', 'declare_parameters', 'log_lines', 'qos_profile']


def declare_parameters(
    node: Any,
    table: Mapping[str, tuple[Any, str]],
    *,
    tunable: Collection[str] = (),
    read_only: bool = True,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    error: type[Exception] = ValueError,
) -> dict[str, Any]:
    """Declare every parameter of a package table on `node`; return the values it got.

    Each gets a ParameterDescriptor that ``ros2 param describe`` shows: the table's
    description, ``read_only`` unless the name is in `tunable` (so rclpy itself refuses a set,
    with its own message, and no node writes that refusal by hand), a floating-point or integer
    range where `bounds` gives one (closed: the package's validate keeps its open ends), and
    dynamic typing for lists (an empty default list would otherwise be typed as bytes).

    Args:
        node: the rclpy Node.
        table: name -> (default, description).
        tunable: the names that may change while the node runs.
        read_only: False for a node whose own rule decides (the plant: until it starts).
        bounds: name -> (lo, hi) of scalar parameters.
        error: the package's config error: an override rclpy refuses at declaration (a value
            of the wrong type, or outside its range) is raised as this, naming the parameter,
            so the node ends with "bad parameters" (exit 2) instead of a traceback.
    """
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

    for name, (default, description) in table.items():
        descriptor = ParameterDescriptor(
            description=description,
            read_only=read_only and name not in tunable,
            dynamic_typing=isinstance(default, list),
        )
        lo_hi = (bounds or {}).get(name)
        if lo_hi is not None and not isinstance(default, bool):
            lo, hi = lo_hi
            if isinstance(default, float):
                descriptor.floating_point_range = [
                    FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
                ]
            elif isinstance(default, int):
                descriptor.integer_range = [
                    IntegerRange(from_value=int(lo), to_value=int(hi), step=1)
                ]
        try:
            node.declare_parameter(name, default, descriptor)
        except (InvalidParameterTypeException, InvalidParameterValueException) as err:
            raise error(f'{name}: {err}') from None
    return {name: node.get_parameter(name).value for name in table}


def log_lines(logger: Any, lines: Iterable[tuple[str, str]], throttle_s: float = 0.0) -> None:
    """Log the (level, text) lines a ROS-free core returned ('info', 'warning', 'error', or
    'throttled_warning': at most one per `throttle_s`).

    One call site per severity: rclpy refuses ("Logger severity cannot be changed between
    calls") a line that logs at one severity and then at another.
    """
    for level, text in lines:
        if level == 'throttled_warning':
            logger.warning(text, throttle_duration_sec=throttle_s)
        elif level == 'warning':
            logger.warning(text)
        elif level == 'error':
            logger.error(text)
        else:
            logger.info(text)


def qos_profile(kind: str, role: str) -> Any:
    """The rclpy QoSProfile of a QoS kind of the graph table (needle_plant.topics.QOS).

    Args:
        kind: 'tick', 'latched' or 'clock'.
        role: 'pub' or 'sub'.
    """
    from needle_plant.topics import QOS
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    spec = QOS[kind][role]
    values: dict[str, Any] = {
        'reliability': ReliabilityPolicy[str(spec['reliability'])],
        'history': HistoryPolicy[str(spec['history'])],
        'durability': DurabilityPolicy[str(spec['durability'])],
    }
    if 'depth' in spec:
        values['depth'] = int(spec['depth'])  # type: ignore[call-overload]
    return QoSProfile(**values)


class DropCounter:
    """Counts the messages a node skips, per topic, warns (throttled) and reports them.

    Every node has one. ``count(topic, why)`` counts and logs a warning at most every
    ``warn_period_s`` (wall) per topic, naming the reason and the totals; every
    ``publish_period_s`` (wall) the node publishes a diagnostic_msgs/DiagnosticArray on
    ``/diagnostics`` (the ROS convention for health reports) with one status named after the
    node: level WARN once anything was skipped, and one key per topic (``dropped <topic>``),
    plus the transport's own drops (``transport <topic>``: samples the middleware could not
    decode; reported where the runtime exposes them, as rclpy_zenoh does).

    Args:
        node: the rclpy node.
        warn_period_s: least wall time between two warnings of one topic.
        publish_period_s: wall period of /diagnostics (0: never on a timer).
    """

    def __init__(
        self, node: Any, *, warn_period_s: float = 2.0, publish_period_s: float = 1.0
    ) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.clock import Clock, ClockType

        self._node = node
        self.counts: dict[str, int] = {}
        self._warned_at: dict[str, float] = {}
        self._warn_period_s = warn_period_s
        self._pub = node.create_publisher(
            DiagnosticArray, '/diagnostics', qos_profile('diagnostics', 'pub')
        )
        self._subscriptions: dict[str, Any] = {}
        if publish_period_s > 0:
            node.create_timer(
                publish_period_s, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME)
            )

    def subscribe(self, msg_type: Any, topic: str, callback: Any, qos: Any) -> Any:
        """``node.create_subscription(...)`` whose transport drops are reported here."""
        subscription = self._node.create_subscription(msg_type, topic, callback, qos)
        self._subscriptions[topic] = subscription
        return subscription

    @property
    def total(self) -> int:
        """Messages skipped so far, every topic."""
        return sum(self.counts.values())

    def count(self, topic: str, why: str, *, log: bool = True) -> None:
        """One skipped message on `topic` because of `why` (`log`: warn, throttled)."""
        import time

        self.counts[topic] = self.counts.get(topic, 0) + 1
        if not log:
            return
        now = time.monotonic()
        last = self._warned_at.get(topic)
        if last is None or now - last >= self._warn_period_s:
            self._warned_at[topic] = now
            label = topic.rsplit('/', 1)[-1]
            self._node.get_logger().warning(
                f'skipped bad {label} message ({why}); bad messages so far: {self.counts}'
            )

    def transport_drops(self) -> dict[str, int]:
        """Per topic, samples the middleware dropped as malformed (rclpy_zenoh only)."""
        out = {}
        for topic, sub in self._subscriptions.items():
            n = getattr(sub, 'malformed_count', None)
            if isinstance(n, int) and n:
                out[topic] = n
        return out

    def publish(self) -> None:
        """One /diagnostics report now."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        status = DiagnosticStatus()
        status.name = self._node.get_name()
        status.hardware_id = 'needle-steering'
        transport = self.transport_drops()
        bad = self.total + sum(transport.values())
        status.level = DiagnosticStatus.WARN if bad else DiagnosticStatus.OK
        status.message = f'{bad} messages skipped' if bad else 'ok'
        status.values = [
            *(KeyValue(key=f'dropped {t}', value=str(n)) for t, n in sorted(self.counts.items())),
            *(KeyValue(key=f'transport {t}', value=str(n)) for t, n in sorted(transport.items())),
        ]
        msg = DiagnosticArray()
        msg.header.stamp = self._node.get_clock().now().to_msg()
        msg.status = [status]
        self._pub.publish(msg)
