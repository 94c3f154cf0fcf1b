"""Quality of service profiles and policies, as in rclpy.qos (Jazzy)."""

from __future__ import annotations

import warnings
from enum import Enum, IntEnum
from typing import Any

from rclpy.duration import Duration

try:
    from rclpy.exceptions import InvalidQoSProfileException
except ImportError:  # pragma: no cover - only while rclpy.exceptions is being written

    class InvalidQoSProfileException(Exception):  # type: ignore[no-redef]
        """Raised when constructing a QoSProfile with invalid arguments."""

        def __init__(self, *args: object) -> None:
            Exception.__init__(self, 'Invalid QoSProfile', *args)


__all__ = [
    'DeadlineMissedInfo',
    'DurabilityPolicy',
    'HistoryPolicy',
    'InvalidQoSProfileException',
    'LivelinessPolicy',
    'QoSDurabilityPolicy',
    'QoSHistoryPolicy',
    'QoSLivelinessPolicy',
    'QoSPolicyKind',
    'QoSPresetProfiles',
    'QoSProfile',
    'QoSReliabilityPolicy',
    'ReliabilityPolicy',
    'qos_profile_action_status_default',
    'qos_profile_best_available',
    'qos_profile_parameter_events',
    'qos_profile_parameters',
    'qos_profile_rosout_default',
    'qos_profile_sensor_data',
    'qos_profile_services_default',
    'qos_profile_system_default',
    'qos_profile_unknown',
]


class QoSPolicyKind(IntEnum):
    """Kinds of QoS policies (used in incompatibility reports)."""

    INVALID = 1 << 0
    DURABILITY = 1 << 1
    DEADLINE = 1 << 2
    LIVELINESS = 1 << 3
    RELIABILITY = 1 << 4
    HISTORY = 1 << 5
    LIFESPAN = 1 << 6


class _ShortKeyMixin:
    """`short_keys()`, `get_from_short_key()` and `.short_key` as rclpy's QoSPolicyEnum."""

    @classmethod
    def short_keys(cls) -> list[str]:
        """Lower-case names of the members."""
        return [m.name.lower() for m in cls]  # type: ignore[attr-defined]

    @classmethod
    def get_from_short_key(cls, name: str) -> int:
        """Member value for a short key such as 'reliable'."""
        return cls[name.upper()].value  # type: ignore[index]

    @property
    def short_key(self) -> str:
        """Lower-case member name."""
        return self.name.lower()  # type: ignore[attr-defined]


class HistoryPolicy(_ShortKeyMixin, IntEnum):
    """History policy."""

    SYSTEM_DEFAULT = 0
    KEEP_LAST = 1
    KEEP_ALL = 2
    UNKNOWN = 3


class ReliabilityPolicy(_ShortKeyMixin, IntEnum):
    """Reliability policy."""

    SYSTEM_DEFAULT = 0
    RELIABLE = 1
    BEST_EFFORT = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class DurabilityPolicy(_ShortKeyMixin, IntEnum):
    """Durability policy."""

    SYSTEM_DEFAULT = 0
    TRANSIENT_LOCAL = 1
    VOLATILE = 2
    UNKNOWN = 3
    BEST_AVAILABLE = 4


class LivelinessPolicy(_ShortKeyMixin, IntEnum):
    """Liveliness policy."""

    SYSTEM_DEFAULT = 0
    AUTOMATIC = 1
    MANUAL_BY_TOPIC = 3
    UNKNOWN = 4
    BEST_AVAILABLE = 5


# Deprecated aliases that rclpy still exports.
QoSHistoryPolicy = HistoryPolicy
QoSReliabilityPolicy = ReliabilityPolicy
QoSDurabilityPolicy = DurabilityPolicy
QoSLivelinessPolicy = LivelinessPolicy

_INFINITE = Duration(seconds=0)


class QoSProfile:
    """A QoS profile; `history` and/or `depth` are required (depth alone means KEEP_LAST)."""

    __slots__ = (
        '_avoid_ros_namespace_conventions',
        '_deadline',
        '_depth',
        '_durability',
        '_history',
        '_lifespan',
        '_liveliness',
        '_liveliness_lease_duration',
        '_reliability',
    )

    def __init__(self, **kwargs: Any) -> None:
        unknown = set(kwargs) - {s[1:] for s in self.__slots__}
        if unknown:
            raise TypeError(
                f'Invalid arguments passed to constructor: {", ".join(sorted(unknown))}'
            )
        if 'history' not in kwargs:
            if 'depth' not in kwargs:
                raise InvalidQoSProfileException('History and/or depth settings are required.')
            kwargs['history'] = HistoryPolicy.KEEP_LAST
        self.history = kwargs['history']
        if self.history == HistoryPolicy.KEEP_LAST and 'depth' in kwargs and kwargs['depth'] == 0:
            warnings.warn(
                "A zero depth with KEEP_LAST doesn't make sense; no data could be stored. "
                'This will be interpreted as SYSTEM_DEFAULT',
                stacklevel=2,
            )
        self.depth = kwargs.get('depth', 10)
        self.reliability = kwargs.get('reliability', ReliabilityPolicy.RELIABLE)
        self.durability = kwargs.get('durability', DurabilityPolicy.VOLATILE)
        self.lifespan = kwargs.get('lifespan', _INFINITE)
        self.deadline = kwargs.get('deadline', _INFINITE)
        self.liveliness = kwargs.get('liveliness', LivelinessPolicy.SYSTEM_DEFAULT)
        self.liveliness_lease_duration = kwargs.get('liveliness_lease_duration', _INFINITE)
        self.avoid_ros_namespace_conventions = kwargs.get('avoid_ros_namespace_conventions', False)

    # Properties mirror rclpy: enums are coerced, durations type-checked.
    @property
    def history(self) -> HistoryPolicy:
        """History policy."""
        return self._history

    @history.setter
    def history(self, value: HistoryPolicy | int) -> None:
        self._history = HistoryPolicy(value)

    @property
    def depth(self) -> int:
        """History depth (KEEP_LAST)."""
        return self._depth

    @depth.setter
    def depth(self, value: int) -> None:
        if isinstance(value, bool) or not isinstance(value, int):
            raise TypeError(f'depth must be an int, got {type(value).__name__}')
        if value < 0:
            raise ValueError('depth must be non-negative')
        self._depth = value

    @property
    def reliability(self) -> ReliabilityPolicy:
        """Reliability policy."""
        return self._reliability

    @reliability.setter
    def reliability(self, value: ReliabilityPolicy | int) -> None:
        self._reliability = ReliabilityPolicy(value)

    @property
    def durability(self) -> DurabilityPolicy:
        """Durability policy."""
        return self._durability

    @durability.setter
    def durability(self, value: DurabilityPolicy | int) -> None:
        self._durability = DurabilityPolicy(value)

    @property
    def liveliness(self) -> LivelinessPolicy:
        """Liveliness policy."""
        return self._liveliness

    @liveliness.setter
    def liveliness(self, value: LivelinessPolicy | int) -> None:
        self._liveliness = LivelinessPolicy(value)

    @staticmethod
    def _duration(value: Any, name: str) -> Duration:
        if not isinstance(value, Duration):
            raise TypeError(f'{name} must be a rclpy.duration.Duration')
        return value

    @property
    def lifespan(self) -> Duration:
        """Lifespan (0 = infinite)."""
        return self._lifespan

    @lifespan.setter
    def lifespan(self, value: Duration) -> None:
        self._lifespan = self._duration(value, 'lifespan')

    @property
    def deadline(self) -> Duration:
        """Deadline (0 = infinite)."""
        return self._deadline

    @deadline.setter
    def deadline(self, value: Duration) -> None:
        self._deadline = self._duration(value, 'deadline')

    @property
    def liveliness_lease_duration(self) -> Duration:
        """Liveliness lease duration (0 = infinite)."""
        return self._liveliness_lease_duration

    @liveliness_lease_duration.setter
    def liveliness_lease_duration(self, value: Duration) -> None:
        self._liveliness_lease_duration = self._duration(value, 'liveliness_lease_duration')

    @property
    def avoid_ros_namespace_conventions(self) -> bool:
        """Whether ROS namespace conventions are bypassed."""
        return self._avoid_ros_namespace_conventions

    @avoid_ros_namespace_conventions.setter
    def avoid_ros_namespace_conventions(self, value: bool) -> None:
        self._avoid_ros_namespace_conventions = bool(value)

    def _key(self) -> tuple:
        return tuple(getattr(self, s) for s in self.__slots__)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, QoSProfile):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __repr__(self) -> str:
        fields = ', '.join(f'{s[1:]}={getattr(self, s)!r}' for s in self.__slots__)
        return f'QoSProfile({fields})'


qos_profile_system_default = QoSProfile(
    history=HistoryPolicy.SYSTEM_DEFAULT,
    depth=0,
    reliability=ReliabilityPolicy.SYSTEM_DEFAULT,
    durability=DurabilityPolicy.SYSTEM_DEFAULT,
    liveliness=LivelinessPolicy.SYSTEM_DEFAULT,
)
qos_profile_sensor_data = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=5,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)
qos_profile_services_default = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
qos_profile_parameters = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
qos_profile_parameter_events = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
qos_profile_action_status_default = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
qos_profile_rosout_default = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    lifespan=Duration(seconds=10),
)
qos_profile_unknown = QoSProfile(
    history=HistoryPolicy.UNKNOWN,
    depth=0,
    reliability=ReliabilityPolicy.UNKNOWN,
    durability=DurabilityPolicy.UNKNOWN,
    liveliness=LivelinessPolicy.UNKNOWN,
)
qos_profile_best_available = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.BEST_AVAILABLE,
    durability=DurabilityPolicy.BEST_AVAILABLE,
    liveliness=LivelinessPolicy.BEST_AVAILABLE,
)


class QoSPresetProfiles(Enum):
    """Named QoS presets (`ros2 topic pub --qos-profile sensor_data`)."""

    UNKNOWN = qos_profile_unknown
    SYSTEM_DEFAULT = qos_profile_system_default
    SENSOR_DATA = qos_profile_sensor_data
    SERVICES_DEFAULT = qos_profile_services_default
    PARAMETERS = qos_profile_parameters
    PARAMETER_EVENTS = qos_profile_parameter_events
    ACTION_STATUS_DEFAULT = qos_profile_action_status_default
    BEST_AVAILABLE = qos_profile_best_available

    @classmethod
    def short_keys(cls) -> list[str]:
        """Lower-case preset names."""
        return [m.name.lower() for m in cls]

    @classmethod
    def get_from_short_key(cls, name: str) -> QoSProfile:
        """Preset profile for a short key such as 'sensor_data'."""
        return cls[name.upper()].value


class DeadlineMissedInfo:
    """Placeholder for rclpy's QoS event info (events are not generated over Zenoh)."""

    total_count = 0
    total_count_change = 0


def qos_profile_from_arg(qos: QoSProfile | int) -> QoSProfile:
    """Turn the `qos_profile` argument of create_publisher/subscription into a profile.

    Raises:
        ValueError: for a negative depth.
        TypeError: for anything but a QoSProfile or an int.
    """
    if isinstance(qos, QoSProfile):
        return qos
    if isinstance(qos, int) and not isinstance(qos, bool):
        if qos < 0:
            raise ValueError('history depth must be greater than or equal to zero')
        return QoSProfile(depth=qos)
    raise TypeError(f'Expected QoSProfile or int, but received {type(qos)!r}')
