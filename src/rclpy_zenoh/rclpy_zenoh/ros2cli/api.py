"""Graph-free logic of the `ros2` verbs (as ros2cli's `api` modules): unit-testable, no node.

Covers the YAML 1.1 value typing of ``ros2 param set``, the ``--field`` selection, truncation
of long arrays and strings, CSV rows, ``ros2 topic hz`` statistics, QoS adaptation to the
publishers of a topic, hidden names and the text layouts of the verbs.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from collections.abc import Iterable, Sequence
from typing import Any

import yaml

__all__ = [
    'DEFAULT_TRUNCATE_LENGTH',
    'HzStats',
    'adapt_qos',
    'format_hz',
    'format_parameter_value',
    'is_hidden_name',
    'message_to_csv',
    'parameter_dump_dict',
    'parse_yaml_values',
    'python_value_to_parameter_value',
    'select_field',
]

DEFAULT_TRUNCATE_LENGTH = 128
# ros2topic hz keeps this many intervals by default.
DEFAULT_HZ_WINDOW = 10000

# Parameter types (rcl_interfaces/msg/ParameterType).
PARAMETER_NOT_SET = 0
PARAMETER_BOOL = 1
PARAMETER_INTEGER = 2
PARAMETER_DOUBLE = 3
PARAMETER_STRING = 4
PARAMETER_BYTE_ARRAY = 5
PARAMETER_BOOL_ARRAY = 6
PARAMETER_INTEGER_ARRAY = 7
PARAMETER_DOUBLE_ARRAY = 8
PARAMETER_STRING_ARRAY = 9


class CliInputError(ValueError):
    """Bad user input; the message is what the verb prints before exiting 1."""


# --- names ---------------------------------------------------------------------------------


def is_hidden_name(name: str) -> bool:
    """True when any token of a topic, service or node name starts with '_' (rcl's rule)."""
    return any(token.startswith('_') for token in name.split('/') if token)


def fully_qualified(name: str) -> str:
    """A topic/service/node name as given on the command line, made absolute ('x' -> '/x')."""
    return name if name.startswith('/') else '/' + name


# --- message values ------------------------------------------------------------------------


def parse_yaml_values(text: str | None) -> dict[str, Any]:
    """Field values of a message from YAML text (``'{data: x}'``); empty text gives ``{}``.

    Raises:
        CliInputError: the YAML does not parse or is not a mapping.
    """
    if text is None or not text.strip():
        return {}
    try:
        values = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise CliInputError(
            f'the passed value needs to be a dictionary in YAML format: {err}'
        ) from err
    if values is None:
        return {}
    if not isinstance(values, dict):
        raise CliInputError('The passed value needs to be a dictionary in YAML format')
    return values


def select_field(msg: Any, field: str | None) -> Any:
    """The sub-value of `msg` at a dotted `field` path (``header.stamp``); `msg` for None.

    Raises:
        CliInputError: a component names no field (ros2topic's message).
    """
    if not field:
        return msg
    value = msg
    for part in field.split('.'):
        if not part:
            continue
        try:
            value = getattr(value, part)
        except AttributeError:
            raise CliInputError(f"Invalid field value '{field}'") from None
    return value


def truncate(value: Any, truncate_length: int | None) -> Any:
    """Plain Python value with lists/strings longer than `truncate_length` cut, plus '...'."""
    from rclpy_zenoh import typesupport

    if truncate_length is not None and truncate_length < 0:
        truncate_length = None
    return typesupport._convert_value(value, truncate_length, False, False)


def _csv_items(value: Any, truncate_length: int | None) -> list[str]:
    from rclpy_zenoh import typesupport

    if typesupport.is_message_class(type(value)):
        out: list[str] = []
        for name in type(value).get_fields_and_field_types():
            out.extend(_csv_items(getattr(value, name), truncate_length))
        return out
    plain = truncate(value, truncate_length)
    if isinstance(plain, list):
        out = []
        for item in plain:
            out.extend(_csv_items(item, truncate_length) if not isinstance(item, str) else [item])
        return out
    return [str(plain)]


def message_to_csv(msg: Any, truncate_length: int | None = None) -> str:
    """One CSV row of every leaf value of `msg`, in field order (rosidl_runtime_py)."""
    return ','.join(_csv_items(msg, truncate_length))


def value_to_text(value: Any, truncate_length: int | None) -> str:
    """Text of a non-message value selected with ``--field`` (one YAML-ish line)."""
    plain = truncate(value, truncate_length)
    return str(plain)


# --- QoS -----------------------------------------------------------------------------------


def adapt_qos(publisher_qos: Sequence[dict[str, Any]]) -> tuple[int, int]:
    """(reliability, durability) enum numbers for a subscription matching every publisher.

    As ros2cli's ``choose_qos``: reliable only when all publishers are reliable, transient
    local only when all are transient local; volatile/reliable when there are none.
    """
    from rclpy_zenoh import wire

    if not publisher_qos:
        return wire.RELIABILITY_RELIABLE, wire.DURABILITY_VOLATILE
    reliable = all(q['reliability'] == wire.RELIABILITY_RELIABLE for q in publisher_qos)
    transient = all(q['durability'] == wire.DURABILITY_TRANSIENT_LOCAL for q in publisher_qos)
    return (
        wire.RELIABILITY_RELIABLE if reliable else wire.RELIABILITY_BEST_EFFORT,
        wire.DURABILITY_TRANSIENT_LOCAL if transient else wire.DURABILITY_VOLATILE,
    )


# --- topic hz ------------------------------------------------------------------------------


class HzStats:
    """Receive-time statistics of one topic, as ros2topic's ROSTopicHz (thread-safe).

    `add(t_ns)` is cheap (called on the transport thread); `compute()` returns
    (rate_hz, min_s, max_s, std_dev_s, window) over the last `window_size` intervals.
    """

    def __init__(self, window_size: int = DEFAULT_HZ_WINDOW) -> None:
        """Keep at most `window_size` inter-arrival intervals (ros2topic's -w)."""
        if window_size < 1:
            raise CliInputError(f'window size must be >= 1, got {window_size}')
        self._lock = threading.Lock()
        self._intervals: deque[int] = deque(maxlen=window_size)
        self._last_ns: int | None = None
        self.count = 0
        self._count_at_print = 0

    def add(self, t_ns: int) -> None:
        """Record one message received at `t_ns` (ns, any monotonic-enough clock)."""
        with self._lock:
            if self._last_ns is not None:
                self._intervals.append(t_ns - self._last_ns)
            self._last_ns = t_ns
            self.count += 1

    def compute(self) -> tuple[float, float, float, float, int] | None:
        """Statistics, or None with fewer than two messages."""
        with self._lock:
            intervals = list(self._intervals)
        n = len(intervals)
        if n == 0:
            return None
        mean_ns = sum(intervals) / n
        rate = 1e9 / mean_ns if mean_ns > 0 else 0.0
        var = sum((x - mean_ns) ** 2 for x in intervals) / n
        return rate, min(intervals) / 1e9, max(intervals) / 1e9, math.sqrt(var) / 1e9, n + 1

    def report(self) -> str | None:
        """The text to print now, or None when nothing new arrived since the last report."""
        with self._lock:
            new = self.count != self._count_at_print
            self._count_at_print = self.count
        if not new:
            return None
        stats = self.compute()
        return None if stats is None else format_hz(*stats)


def format_hz(rate: float, min_s: float, max_s: float, std_s: float, window: int) -> str:
    """ros2topic hz's two lines (without the final newline)."""
    return (
        f'average rate: {rate:.3f}\n'
        f'\tmin: {min_s:.3f}s max: {max_s:.3f}s std dev: {std_s:.5f}s window: {window}'
    )


# --- parameters ----------------------------------------------------------------------------

_LABELS = {
    PARAMETER_BOOL: ('Boolean value is:', 'bool_value'),
    PARAMETER_INTEGER: ('Integer value is:', 'integer_value'),
    PARAMETER_DOUBLE: ('Double value is:', 'double_value'),
    PARAMETER_STRING: ('String value is:', 'string_value'),
    PARAMETER_BYTE_ARRAY: ('Byte values are:', 'byte_array_value'),
    PARAMETER_BOOL_ARRAY: ('Boolean values are:', 'bool_array_value'),
    PARAMETER_INTEGER_ARRAY: ('Integer values are:', 'integer_array_value'),
    PARAMETER_DOUBLE_ARRAY: ('Double values are:', 'double_array_value'),
    PARAMETER_STRING_ARRAY: ('String values are:', 'string_array_value'),
}
_ARRAY_CODES = {PARAMETER_INTEGER_ARRAY: 'q', PARAMETER_DOUBLE_ARRAY: 'd'}


def _plain(value: Any) -> Any:
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def format_parameter_value(value_msg: Any, *, hide_type: bool = False) -> str:
    """``ros2 param get``'s line for an rcl_interfaces/msg/ParameterValue.

    Raises:
        CliInputError: 'Parameter not set' for PARAMETER_NOT_SET, or an unknown type.
    """
    type_ = int(value_msg.type)
    if type_ == PARAMETER_NOT_SET:
        raise CliInputError('Parameter not set')
    if type_ not in _LABELS:
        raise CliInputError(f"Unknown parameter type '{type_}'")
    label, attr = _LABELS[type_]
    value = _plain(getattr(value_msg, attr))
    if type_ in _ARRAY_CODES:
        text = f"array('{_ARRAY_CODES[type_]}', {value!r})"
    elif type_ == PARAMETER_BYTE_ARRAY:
        text = repr([bytes([b]) if isinstance(b, int) else b for b in value])
    else:
        text = str(value)
    return text if hide_type else f'{label} {text}'


def parameter_value_to_python(value_msg: Any) -> Any:
    """The plain Python value of a ParameterValue (None when not set; lists for arrays)."""
    type_ = int(value_msg.type)
    if type_ not in _LABELS:
        return None
    value = _plain(getattr(value_msg, _LABELS[type_][1]))
    if type_ == PARAMETER_BYTE_ARRAY:
        value = [bytes([b]) if isinstance(b, int) else b for b in value]
    return value


def python_value_to_parameter_value(text: str) -> Any:
    """ParameterValue from a ``ros2 param set`` argument, typed by YAML 1.1.

    YAML 1.1 (PyYAML): ``1e3`` stays a string, ``1.0e3`` is a double, ``yes``/``on`` are bools,
    flow lists must be homogeneous (else the whole text is a string).
    """
    from rclpy.parameter import get_parameter_value

    return get_parameter_value(text)


def parameter_dump_dict(node_fqn: str, values: Iterable[tuple[str, Any]]) -> dict[str, Any]:
    """``{node_fqn: {'ros__parameters': {...}}}`` with dotted names nested as maps."""
    params: dict[str, Any] = {}
    for name, value in sorted(values):
        where = params
        parts = name.split('.')
        for part in parts[:-1]:
            nxt = where.setdefault(part, {})
            if not isinstance(nxt, dict):  # a value and a prefix share a name: keep it flat
                where = params
                parts = [name]
                break
            where = nxt
        where[parts[-1]] = value
    return {node_fqn: {'ros__parameters': params}}


def dump_yaml(data: dict[str, Any]) -> str:
    """YAML text as ``ros2 param dump`` writes it (block style)."""
    return yaml.dump(data, default_flow_style=False)


# --- text layouts --------------------------------------------------------------------------


def names_and_types_lines(entries: Iterable[tuple[str, Sequence[str]]], show_types: bool) -> str:
    """One name a line; with `show_types` each line ends with `` [pkg/msg/T]``."""
    lines = []
    for name, types in entries:
        lines.append(f'{name} [{", ".join(types)}]' if show_types else name)
    return '\n'.join(lines)


def node_info_section(entries: Iterable[tuple[str, Sequence[str]]]) -> str:
    """Lines ``    /t: pkg/msg/T`` of one ``ros2 node info`` section (empty string if none)."""
    return '\n'.join(f'    {name}: {", ".join(types)}' for name, types in entries)
