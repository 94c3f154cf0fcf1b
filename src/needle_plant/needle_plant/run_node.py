"""The one `main` shape of every node: init, build, spin, and a clean exit whatever the signals.

Each node module's ``main(args=None)`` is ``return run_node(PlantNode, args=args, ...)``: the
ros2/demos Jazzy shape (init; spin; ``destroy_node()`` and ``rclpy.try_shutdown()`` in a
finally), except that rclpy's own signal handling is not used. Measured on a real Jazzy (rclpy
7.1.3, rmw_zenoh_cpp 0.2.10), that handling ends a node badly in three ways:

- a first SIGINT shuts the context down from rclpy's deferred signal thread but does not wake
  an executor blocked in ``rcl_wait`` (it needs a second signal);
- a SIGTERM wakes it, and the executor then builds its next wait set on the context the thread
  has just shut down: ``RCLError: failed to initialize wait set: the given context is not
  valid``, a traceback and exit 1;
- the thread does not take the Python context lock, so the main thread's ``try_shutdown`` can
  see the context ok and then fail: ``RCLError: failed to shutdown: rcl_shutdown already called
  on the given context`` (fixed upstream after Jazzy, ros2/rclpy#1353); a second SIGINT during
  ``destroy_node()`` raises ``KeyboardInterrupt`` half way (a segmentation fault at exit).

So rclpy is initialised with ``SignalHandlerOptions.NO`` and :func:`defer_signals` takes the
stop signals out of the asynchronous path altogether: it blocks SIGINT / SIGTERM in the main
thread (and so in every thread started after it, which inherit the mask) and starts one thread
that takes them with ``sigwait`` and only notes a stop request. A signal can then never
interrupt the interpreter at an unlucky line, never raise ``KeyboardInterrupt`` and never run
a handler inside another one (a Python handler that takes a lock - ``threading.Event.set`` -
deadlocks when a second signal lands while the first handler holds it: seen as a node that
never exits after a double SIGINT). A handler that only assigns the flag stays installed for
threads that existed before (a console script imports numpy first; its BLAS threads keep the
old mask). The node spins in ``spin_once`` slices of at most :data:`STOP_POLL_S` until a stop
is requested; then the main thread alone destroys the node and shuts the context down. Exit
status: 0 after a stop request at any moment, 2 when the node refuses its parameters (one of
`config_errors`, logged as ``bad parameters: ...``).

The rclpy adapters the nodes share (parameter declaration, QoS profiles, the drop counter, log
lines) are in :mod:`needle_plant.adapters_node`.

The node module calls :func:`defer_signals` before its heavy imports when it runs as
``__main__`` (``python -m pkg.x_node``, what ``needle run`` starts), so the import time is
covered too; console scripts get it when ``main`` starts. What is left is the interpreter's own
start-up: a launcher that wants no window at all starts the node inside
:func:`stop_signals_blocked` (``needle run`` does), so the signals wait, pending, until the
thread of :func:`defer_signals` takes them. After the shutdown, signals are ignored: a late
second one must not kill the interpreter while it finalises (CPython resets its handlers to
SIG_DFL then, but leaves SIG_IGN alone).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from typing import Any

from needle_plant.adapters_node import DropCounter

__all__ = [
    'EXIT_CONFIG_ERROR',
    'EXIT_OK',
    'STOP_SIGNALS',
    'defer_signals',
    'run_node',
    'stop_requested',
    'stop_signals_blocked',
]

EXIT_OK = 0
EXIT_CONFIG_ERROR = 2
#: the signals that ask a node to stop
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: longest spin_once slice [s]: how long a stop request can wait for the main thread
STOP_POLL_S = 0.1

_stop = False  # a stop was requested (assigned by the signal thread or the handler, never reset)
_deferred = False


def _note_stop(signum: int, frame: Any) -> None:
    # A plain assignment: a signal handler must not take a lock (a second signal arriving
    # while the first handler holds it would deadlock the main thread).
    global _stop
    _stop = True


def _take_stop_signals() -> None:
    global _stop
    while True:
        signal.sigwait(STOP_SIGNALS)
        _stop = True


def defer_signals() -> None:
    """From now on SIGINT / SIGTERM set :func:`stop_requested` instead of raising or killing.

    Idempotent; a no-op outside the main thread (the mask of the main thread is what the
    threads started later inherit).
    """
    global _deferred
    if _deferred or threading.current_thread() is not threading.main_thread():
        return
    # blocked here and in every thread started from now on: only the sigwait thread takes them
    # (also what a launcher held back with stop_signals_blocked, pending since the start)
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    for signum in STOP_SIGNALS:
        signal.signal(signum, _note_stop)  # threads older than this call keep the old mask
    threading.Thread(target=_take_stop_signals, name='needle_stop_signals', daemon=True).start()
    _deferred = True


@contextlib.contextmanager
def stop_signals_blocked() -> Iterator[None]:
    """Block SIGINT / SIGTERM in this thread while the block runs.

    A process started inside it (fork + exec inherits the signal mask) starts with them
    blocked: a stop sent during its start-up stays pending instead of interrupting the
    interpreter, and reaches :func:`defer_signals` once the node installed it. Signals sent to
    this process meanwhile are delivered when the block ends.
    """
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _ignore_late_signals() -> None:
    if threading.current_thread() is threading.main_thread():
        for signum in STOP_SIGNALS:
            signal.signal(signum, signal.SIG_IGN)


def stop_requested() -> bool:
    """True once a SIGINT or SIGTERM arrived after :func:`defer_signals`."""
    return _stop


def _shutdown(rclpy: Any) -> None:
    """rclpy.try_shutdown(); a context already shut down by someone else is not a failure."""
    try:
        rclpy.try_shutdown()
    except Exception:
        if rclpy.ok():
            raise  # the context is still up, so the failure is real


def run_node(
    node_class: Callable[[], Any],
    *,
    args: list[str] | None = None,
    logger_name: str,
    config_errors: tuple[type[BaseException], ...] = (),
) -> int:
    """Initialise rclpy, build ``node_class()``, spin it until a stop; return the exit status.

    Args:
        node_class: builds the node (its constructor reads and validates the parameters).
        args: command-line arguments for ``rclpy.init`` (None: ``sys.argv``).
        logger_name: logger for the ``bad parameters`` message (the node's name).
        config_errors: exceptions of the constructor that mean "bad parameters" (exit 2).
    """
    defer_signals()
    if stop_requested():
        _ignore_late_signals()
        return EXIT_OK  # stopped while the module was still importing
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.logging import get_logger
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = None
    code = EXIT_OK
    try:
        if not stop_requested():
            node = node_class()
            executor = SingleThreadedExecutor()
            executor.add_node(node)
        while executor is not None and not stop_requested() and rclpy.ok():
            executor.spin_once(timeout_sec=STOP_POLL_S)
    except config_errors as err:
        get_logger(logger_name).error(f'bad parameters: {err}')
        code = EXIT_CONFIG_ERROR
    except ExternalShutdownException:
        pass  # someone else shut the context down: a stop
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            drops = getattr(node, 'drops', None)
            if isinstance(drops, DropCounter) and rclpy.ok():
                drops.publish()  # the final counts (needle run's watcher reads them)
            node.destroy_node()
        _shutdown(rclpy)
        _ignore_late_signals()
    return code
