"""rclpy.logging: rcutils-style loggers writing `[INFO] [<sec>.<nsec>] [name]: msg` to stderr."""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time as _time
from collections.abc import Callable
from enum import IntEnum
from typing import Any

__all__ = [
    'LoggingSeverity',
    'RcutilsLogger',
    'clear_config',
    'get_logger',
    'get_logger_effective_level',
    'get_logging_directory',
    'get_logging_severity_from_string',
    'initialize',
    'set_logger_level',
]


class LoggingSeverity(IntEnum):
    """Severity levels of rcutils."""

    UNSET = 0
    DEBUG = 10
    INFO = 20
    WARN = 30
    ERROR = 40
    FATAL = 50


_DEFAULT_FORMAT = '[{severity}] [{time}] [{name}]: {message}'
_COLORS = {
    LoggingSeverity.DEBUG: '\033[32m',
    LoggingSeverity.INFO: '',
    LoggingSeverity.WARN: '\033[33m',
    LoggingSeverity.ERROR: '\033[31m',
    LoggingSeverity.FATAL: '\033[31m',
}
_lock = threading.RLock()
_levels: dict[str, LoggingSeverity] = {}
_default_level = LoggingSeverity.INFO
# Logger name -> callable(severity, name, message, function, file, line, time_ns): /rosout sinks.
_rosout_sinks: dict[str, Callable[..., None]] = {}
# Call-site state of the once/skip_first/throttle filters.
_callsite_state: dict[tuple, list[Any]] = {}
_format = os.environ.get('RCUTILS_CONSOLE_OUTPUT_FORMAT', _DEFAULT_FORMAT)


def _use_color() -> bool:
    value = os.environ.get('RCUTILS_COLORIZED_OUTPUT')
    if value is not None:
        return value == '1'
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def get_logging_severity_from_string(log_severity: str) -> LoggingSeverity:
    """Severity for a name such as 'info', 'WARN' or 'warning' (case-insensitive).

    Raises:
        RuntimeError: for an unknown name (as rcutils).
    """
    name = log_severity.strip().upper()
    if name == 'WARNING':
        name = 'WARN'
    try:
        return LoggingSeverity[name]
    except KeyError:
        raise RuntimeError(f'Unknown severity string: {log_severity!r}') from None


def _coerce_level(level: int | str) -> LoggingSeverity:
    if isinstance(level, str):
        return get_logging_severity_from_string(level)
    return LoggingSeverity(level)


def initialize() -> None:
    """Re-read the console format from the environment (rclpy calls this at init)."""
    global _format
    _format = os.environ.get('RCUTILS_CONSOLE_OUTPUT_FORMAT', _DEFAULT_FORMAT)


def clear_config() -> None:
    """Forget all logger levels and call-site filter state."""
    global _default_level
    with _lock:
        _levels.clear()
        _callsite_state.clear()
        _default_level = LoggingSeverity.INFO


def set_logger_level(name: str, level: int | str, detailed_error: bool = False) -> None:
    """Set the level of the logger `name` ('' sets the default level)."""
    global _default_level
    severity = _coerce_level(level)
    with _lock:
        if name == '':
            _default_level = severity if severity != LoggingSeverity.UNSET else LoggingSeverity.INFO
        elif severity == LoggingSeverity.UNSET:
            _levels.pop(name, None)
        else:
            _levels[name] = severity


def get_logger_effective_level(name: str) -> LoggingSeverity:
    """Level of `name`, else of its nearest dotted ancestor, else the default."""
    with _lock:
        current = name
        while True:
            if current in _levels:
                return _levels[current]
            if '.' not in current:
                return _default_level
            current = current.rsplit('.', 1)[0]


def get_logger_level(name: str) -> LoggingSeverity:
    """Level set on `name` itself (UNSET when none)."""
    with _lock:
        return _levels.get(name, LoggingSeverity.UNSET)


def get_logging_directory() -> str:
    """Directory of log files (ROS_LOG_DIR, else ROS_HOME/log, else ~/.ros/log)."""
    if 'ROS_LOG_DIR' in os.environ:
        return os.path.expanduser(os.environ['ROS_LOG_DIR'])
    home = os.environ.get('ROS_HOME', os.path.join(os.path.expanduser('~'), '.ros'))
    return os.path.join(home, 'log')


def _add_rosout_sink(name: str, sink: Callable[..., None]) -> None:
    with _lock:
        _rosout_sinks[name] = sink


def _remove_rosout_sink(name: str) -> None:
    with _lock:
        _rosout_sinks.pop(name, None)


def _find_sink(name: str) -> Callable[..., None] | None:
    if not _rosout_sinks:
        return None
    current = name
    while True:
        sink = _rosout_sinks.get(current)
        if sink is not None or '.' not in current:
            return sink
        current = current.rsplit('.', 1)[0]


def _severity_label(severity: LoggingSeverity) -> str:
    return severity.name


def _emit(severity: LoggingSeverity, name: str, message: str, frame: Any) -> None:
    now_ns = _time.time_ns()
    function_name = file_name = ''
    line_number = 0
    if frame is not None:
        code = frame.f_code
        function_name, file_name, line_number = code.co_name, code.co_filename, frame.f_lineno
    sec, nsec = divmod(now_ns, 1_000_000_000)
    fmt = _format
    if fmt == _DEFAULT_FORMAT:
        line = f'[{_severity_label(severity)}] [{sec}.{nsec:09d}] [{name}]: {message}'
    else:
        fields = {
            'severity': _severity_label(severity),
            'name': name,
            'message': message,
            'time': f'{sec}.{nsec:09d}',
            'time_as_nanoseconds': str(now_ns),
            'function_name': function_name,
            'file_name': file_name,
            'line_number': str(line_number),
            'date_time_with_ms': _time.strftime('%Y-%m-%d %H:%M:%S', _time.localtime(sec))
            + f'.{nsec // 1_000_000:03d}',
        }
        line = fmt
        for key, value in fields.items():
            line = line.replace('{' + key + '}', value)
    if _use_color() and _COLORS.get(severity):
        line = f'{_COLORS[severity]}{line}\033[0m'
    stream = sys.stderr
    if stream is not None:
        with _lock:
            try:
                stream.write(line + '\n')
                stream.flush()
            except (OSError, ValueError):
                pass
    sink = _find_sink(name)
    if sink is not None:
        # A broken /rosout (e.g. a closed session) must never break console logging.
        with contextlib.suppress(Exception):
            sink(severity, name, message, function_name, file_name, line_number, now_ns)


class RcutilsLogger:
    """A named logger; `get_child('x')` gives 'name.x'."""

    def __init__(self, name: str = '') -> None:
        self.name = name

    def __repr__(self) -> str:
        return f'RcutilsLogger(name={self.name!r})'

    def get_child(self, name: str) -> RcutilsLogger:
        """Child logger `<name>.<child>`."""
        if not name:
            raise ValueError('Child logger name must not be empty.')
        full = f'{self.name}.{name}' if self.name else name
        parent_sink = _find_sink(self.name) if self.name else None
        if parent_sink is not None:
            _add_rosout_sink(full, parent_sink)
        return RcutilsLogger(full)

    def set_level(self, level: int | str) -> None:
        """Set this logger's level."""
        set_logger_level(self.name, level)

    def get_effective_level(self) -> LoggingSeverity:
        """Level in effect for this logger."""
        return get_logger_effective_level(self.name)

    def is_enabled_for(self, severity: int) -> bool:
        """True when messages of `severity` are emitted."""
        return LoggingSeverity(severity) >= get_logger_effective_level(self.name)

    def _passes_filters(self, severity: LoggingSeverity, frame: Any, kwargs: dict) -> bool:
        key = (self.name, frame.f_code.co_filename, frame.f_lineno, severity)
        with _lock:
            state = _callsite_state.setdefault(key, [False, False, None])
        if kwargs.get('skip_first') and not state[1]:
            state[1] = True
            return False
        if kwargs.get('once'):
            if state[0]:
                return False
            state[0] = True
        throttle = kwargs.get('throttle_duration_sec')
        if throttle:
            clock = kwargs.get('throttle_time_source_type')
            now_ns = clock.now().nanoseconds if clock is not None else _time.monotonic_ns()
            if state[2] is not None and now_ns - state[2] < throttle * 1e9:
                return False
            state[2] = now_ns
        return True

    def log(self, message: Any, severity: int, **kwargs: Any) -> bool:
        """Log `message` at `severity`; kwargs once/skip_first/throttle_duration_sec.

        Returns:
            True when the message was emitted.
        """
        severity = LoggingSeverity(severity)
        unknown = set(kwargs) - {
            'once',
            'skip_first',
            'throttle_duration_sec',
            'throttle_time_source_type',
            'name',
            '_frame_depth',
        }
        if unknown:
            raise TypeError(f'Unsupported logging filter keyword(s): {", ".join(sorted(unknown))}')
        if kwargs.get('once') and kwargs.get('skip_first'):
            raise ValueError("'once' and 'skip_first' cannot be combined")
        name = kwargs.get('name', self.name)
        if severity < get_logger_effective_level(name):
            return False
        frame = sys._getframe(kwargs.get('_frame_depth', 1))
        if (
            kwargs.get('once') or kwargs.get('skip_first') or kwargs.get('throttle_duration_sec')
        ) and not self._passes_filters(severity, frame, kwargs):
            return False
        _emit(severity, name, str(message), frame)
        return True

    def debug(self, message: Any, **kwargs: Any) -> bool:
        """Log at DEBUG."""
        return self.log(message, LoggingSeverity.DEBUG, _frame_depth=2, **kwargs)

    def info(self, message: Any, **kwargs: Any) -> bool:
        """Log at INFO."""
        return self.log(message, LoggingSeverity.INFO, _frame_depth=2, **kwargs)

    def warning(self, message: Any, **kwargs: Any) -> bool:
        """Log at WARN."""
        return self.log(message, LoggingSeverity.WARN, _frame_depth=2, **kwargs)

    def warn(self, message: Any, **kwargs: Any) -> bool:
        """Log at WARN (deprecated alias of warning)."""
        return self.log(message, LoggingSeverity.WARN, _frame_depth=2, **kwargs)

    def error(self, message: Any, **kwargs: Any) -> bool:
        """Log at ERROR."""
        return self.log(message, LoggingSeverity.ERROR, _frame_depth=2, **kwargs)

    def fatal(self, message: Any, **kwargs: Any) -> bool:
        """Log at FATAL."""
        return self.log(message, LoggingSeverity.FATAL, _frame_depth=2, **kwargs)


_root_logger = RcutilsLogger()


def get_logger(name: str) -> RcutilsLogger:
    """Logger named `name`.

    Raises:
        ValueError: for an empty name.
    """
    if not name:
        raise ValueError('Logger name must not be empty.')
    return _root_logger.get_child(name)
