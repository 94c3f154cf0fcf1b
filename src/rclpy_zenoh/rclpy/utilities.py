"""rclpy.utilities: the default context and small helpers."""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

from rclpy.context import Context

if TYPE_CHECKING:
    from rclpy.duration import Duration

__all__ = [
    'get_available_rmw_implementations',
    'get_default_context',
    'get_rmw_implementation_identifier',
    'ok',
    'remove_ros_args',
    'shutdown',
    'timeout_sec_to_nsec',
    'try_shutdown',
]

_default_context: Context | None = None
_default_lock = threading.Lock()


def get_default_context(*, shutting_down: bool = False) -> Context:
    """The global default context (`shutting_down=True` detaches it, so init can run again)."""
    global _default_context
    with _default_lock:
        if _default_context is None:
            _default_context = Context()
        context = _default_context
        if shutting_down:
            _default_context = None
        return context


def remove_ros_args(args: list[str] | None = None) -> list[str]:
    """`args` (default sys.argv) without the --ros-args ... [--] sections."""
    import sys

    from rclpy_zenoh.arguments import remove_ros_args as _remove

    return _remove(list(sys.argv if args is None else args))


def ok(*, context: Context | None = None) -> bool:
    """True if the context (default: global) is initialised and not shut down."""
    return (get_default_context() if context is None else context).ok()


def shutdown(*, context: Context | None = None) -> None:
    """Shut down the context (default: global); raises if not initialised or already down."""
    if context is None:
        context = get_default_context(shutting_down=True)
    context.shutdown()


def try_shutdown(*, context: Context | None = None) -> None:
    """Shut down the context if it is still ok."""
    if context is None:
        context = get_default_context(shutting_down=True)
    context.try_shutdown()


def get_rmw_implementation_identifier() -> str:
    """'rmw_zenoh_cpp': the wire protocol this rclpy speaks."""
    return 'rmw_zenoh_cpp'


def get_available_rmw_implementations() -> set[str]:
    """The RMW implementations available (only Zenoh)."""
    return {'rmw_zenoh_cpp'}


def timeout_sec_to_nsec(timeout_sec: float | None) -> int:
    """Seconds to nanoseconds; None or negative means infinite (-1)."""
    if timeout_sec is None or timeout_sec < 0:
        return -1
    return int(float(timeout_sec) * 1e9)


def duration_to_sec(duration: Duration) -> float:
    """Duration in seconds (float)."""
    return duration.nanoseconds / 1e9
