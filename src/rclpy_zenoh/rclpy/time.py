"""rclpy.time.Time: a point in time of one clock type, in integer nanoseconds."""

from __future__ import annotations

from typing import Any

from rclpy.clock_type import ClockType
from rclpy.duration import Duration

__all__ = ['Time']

_S_TO_NS = 1_000_000_000


class Time:
    """`Time(*, seconds=0, nanoseconds=0, clock_type=ClockType.SYSTEM_TIME)`; never negative."""

    __slots__ = ('_clock_type', '_nanoseconds')

    def __init__(
        self,
        *,
        seconds: float = 0,
        nanoseconds: int = 0,
        clock_type: ClockType = ClockType.SYSTEM_TIME,
    ) -> None:
        if not isinstance(clock_type, ClockType):
            raise TypeError('Clock type must be a ClockType enum')
        if seconds < 0:
            raise ValueError('Seconds value must not be negative')
        if nanoseconds < 0:
            raise ValueError('Nanoseconds value must not be negative')
        total = int(seconds * _S_TO_NS) + int(nanoseconds)
        if total >= 2**63:
            raise OverflowError(f'Total nanoseconds value is too large to store: {total}')
        self._nanoseconds = total
        self._clock_type = clock_type

    @property
    def nanoseconds(self) -> int:
        """Nanoseconds since the clock's epoch."""
        return self._nanoseconds

    def seconds_nanoseconds(self) -> tuple[int, int]:
        """(seconds, nanoseconds) with 0 <= nanoseconds < 1e9."""
        return divmod(self._nanoseconds, _S_TO_NS)

    @property
    def clock_type(self) -> ClockType:
        """The clock type this time belongs to."""
        return self._clock_type

    def __repr__(self) -> str:
        return f'Time(nanoseconds={self._nanoseconds}, clock_type={self._clock_type.name})'

    def __add__(self, other: Any) -> Time:
        if isinstance(other, Duration):
            return Time(
                nanoseconds=self._nanoseconds + other.nanoseconds, clock_type=self._clock_type
            )
        return NotImplemented

    def __radd__(self, other: Any) -> Time:
        return self.__add__(other)

    def __sub__(self, other: Any) -> Any:
        if isinstance(other, Time):
            if self._clock_type != other._clock_type:
                raise TypeError("Can't subtract times with different clock types")
            return Duration(nanoseconds=self._nanoseconds - other._nanoseconds)
        if isinstance(other, Duration):
            if self._nanoseconds - other.nanoseconds < 0:
                raise ValueError('Subtracting the duration would give a negative time')
            return Time(
                nanoseconds=self._nanoseconds - other.nanoseconds, clock_type=self._clock_type
            )
        return NotImplemented

    def _other_ns(self, other: Any) -> int:
        if not isinstance(other, Time):
            raise TypeError("Can't compare time with object of type: ", type(other))
        if self._clock_type != other._clock_type:
            raise TypeError("Can't compare times with different clock types")
        return other._nanoseconds

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Time):
            return self._nanoseconds == self._other_ns(other)
        return NotImplemented

    def __ne__(self, other: object) -> bool:
        result = self.__eq__(other)
        return result if result is NotImplemented else not result

    def __lt__(self, other: Time) -> bool:
        return self._nanoseconds < self._other_ns(other)

    def __le__(self, other: Time) -> bool:
        return self._nanoseconds <= self._other_ns(other)

    def __gt__(self, other: Time) -> bool:
        return self._nanoseconds > self._other_ns(other)

    def __ge__(self, other: Time) -> bool:
        return self._nanoseconds >= self._other_ns(other)

    def __hash__(self) -> int:
        return hash((self._nanoseconds, self._clock_type))

    def to_msg(self) -> Any:
        """builtin_interfaces/msg/Time."""
        from builtin_interfaces.msg import Time as TimeMsg

        sec, nanosec = self.seconds_nanoseconds()
        return TimeMsg(sec=sec, nanosec=nanosec)

    @classmethod
    def from_msg(cls, msg: Any, clock_type: ClockType = ClockType.ROS_TIME) -> Time:
        """From builtin_interfaces/msg/Time (ROS_TIME by default, as rclpy)."""
        return cls(seconds=msg.sec, nanoseconds=msg.nanosec, clock_type=clock_type)
