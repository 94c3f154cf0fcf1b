"""rclpy.signals: SIGINT/SIGTERM handlers that shut down every context.

SIGINT chains to the previous Python handler (KeyboardInterrupt in the main thread by
default); SIGTERM does not chain, so `spin` raises ExternalShutdownException instead.
"""

from __future__ import annotations

import signal
import threading
from enum import IntEnum
from typing import Any

__all__ = [
    'SignalHandlerGuardCondition',
    'SignalHandlerOptions',
    'get_current_signal_handlers_options',
    'install_signal_handlers',
    'uninstall_signal_handlers',
]


class SignalHandlerOptions(IntEnum):
    """Which signal handlers rclpy.init installs."""

    NO = 0
    SIGINT = 1
    SIGTERM = 2
    ALL = 3


_lock = threading.Lock()
_current = SignalHandlerOptions.NO
_previous: dict[int, Any] = {}


def _shutdown_contexts() -> None:
    from rclpy.context import live_contexts

    for context in live_contexts():
        context._shutdown_from_signal()


def _on_sigint(signum: int, frame: Any) -> None:
    _shutdown_contexts()
    previous = _previous.get(signal.SIGINT)
    if callable(previous):
        previous(signum, frame)
    elif previous != signal.SIG_IGN:
        raise KeyboardInterrupt


def _on_sigterm(signum: int, frame: Any) -> None:
    _shutdown_contexts()


def install_signal_handlers(options: SignalHandlerOptions = SignalHandlerOptions.ALL) -> None:
    """Install the handlers (idempotent; ignored outside the main thread)."""
    global _current
    options = SignalHandlerOptions(options)
    if threading.current_thread() is not threading.main_thread():
        return
    with _lock:
        if _current != SignalHandlerOptions.NO:
            return
        if options in (SignalHandlerOptions.SIGINT, SignalHandlerOptions.ALL):
            _previous[signal.SIGINT] = signal.signal(signal.SIGINT, _on_sigint)
        if options in (SignalHandlerOptions.SIGTERM, SignalHandlerOptions.ALL):
            _previous[signal.SIGTERM] = signal.signal(signal.SIGTERM, _on_sigterm)
        _current = options


def get_current_signal_handlers_options() -> SignalHandlerOptions:
    """Options of the installed handlers (NO when none)."""
    return _current


def uninstall_signal_handlers() -> None:
    """Restore the handlers that were in place before install_signal_handlers()."""
    global _current
    if threading.current_thread() is not threading.main_thread():
        return
    with _lock:
        for signum, previous in list(_previous.items()):
            if previous is not None:
                signal.signal(signum, previous)
        _previous.clear()
        _current = SignalHandlerOptions.NO


class SignalHandlerGuardCondition:
    """Compatibility name; executors here are woken by context shutdown callbacks."""

    def __init__(self, context: Any = None) -> None:
        self.context = context

    def destroy(self) -> None:
        """Nothing to release."""
