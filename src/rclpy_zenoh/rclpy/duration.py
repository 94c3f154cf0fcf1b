"""rclpy.duration.Duration: a signed span of time in integer nanoseconds."""

from __future__ import annotations

from typing import Any

__all__ = ['Duration', 'Infinite']

_S_TO_NS = 1_000_000_000


class Duration:
    """A span of time; `Duration(*, seconds=0, nanoseconds=0)`, stored as int nanoseconds."""

    __slots__ = ('_nanoseconds',)

    def __init__(self, *, seconds: float = 0, nanoseconds: int = 0) -> None:
        total = int(seconds * _S_TO_NS) + int(nanoseconds)
        # rcl stores durations as int64.
        if not -(2**63) <= total < 2**63:
            raise OverflowError(f'Total nanoseconds value is too large to store: {total}')
        self._nanoseconds = total

    @property
    def nanoseconds(self) -> int:
        """The span in nanoseconds."""
        return self._nanoseconds

    def __repr__(self) -> str:
        return f'Duration(nanoseconds={self._nanoseconds})'

    def __str__(self) -> str:
        if self == Infinite:
            return 'Infinite'
        return f'{self._nanoseconds} nanoseconds'

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Duration):
            return self._nanoseconds == other._nanoseconds
        return NotImplemented

    def __ne__(self, other: object) -> bool:
        result = self.__eq__(other)
        return result if result is NotImplemented else not result

    def _cmp(self, other: Any) -> int:
        if not isinstance(other, Duration):
            raise TypeError("Can't compare duration with object of type: ", type(other))
        return other._nanoseconds

    def __lt__(self, other: Duration) -> bool:
        return self._nanoseconds < self._cmp(other)

    def __le__(self, other: Duration) -> bool:
        return self._nanoseconds <= self._cmp(other)

    def __gt__(self, other: Duration) -> bool:
        return self._nanoseconds > self._cmp(other)

    def __ge__(self, other: Duration) -> bool:
        return self._nanoseconds >= self._cmp(other)

    def __hash__(self) -> int:
        return hash(self._nanoseconds)

    def __add__(self, other: Any) -> Any:
        if isinstance(other, Duration):
            return Duration(nanoseconds=self._nanoseconds + other._nanoseconds)
        return NotImplemented

    def __sub__(self, other: Any) -> Any:
        if isinstance(other, Duration):
            return Duration(nanoseconds=self._nanoseconds - other._nanoseconds)
        return NotImplemented

    def __mul__(self, other: Any) -> Duration:
        if isinstance(other, (int, float)) and not isinstance(other, bool):
            return Duration(nanoseconds=int(self._nanoseconds * other))
        raise TypeError(f'Cannot multiply a Duration by {type(other).__name__}')

    __rmul__ = __mul__

    def to_msg(self) -> Any:
        """builtin_interfaces/msg/Duration (sec, nanosec with 0 <= nanosec < 1e9)."""
        from builtin_interfaces.msg import Duration as DurationMsg

        sec, nanosec = divmod(self._nanoseconds, _S_TO_NS)
        return DurationMsg(sec=sec, nanosec=nanosec)

    @classmethod
    def from_msg(cls, msg: Any) -> Duration:
        """From builtin_interfaces/msg/Duration."""
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec)

    def get_c_duration(self) -> Duration:
        """Compatibility shim: rclpy returns the C handle; here the object itself."""
        return self


# rmw's "infinite" duration (RMW_DURATION_INFINITE = INT64_MAX).
Infinite = Duration(nanoseconds=2**63 - 1)
