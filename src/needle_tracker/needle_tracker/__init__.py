"""needle_tracker: sensor models and Kalman filtering of the needle tip (ROS-free core).

See the package README section in the repository README.
"""

from __future__ import annotations

from needle_tracker.errors import MeasurementError, NeedleTrackerError, TrackerConfigError
from needle_tracker.kalman import DeflectionKF, interleave, nees, nis
from needle_tracker.sensors import FALLAHI_UPDATE_PERIOD_S, PositionSensor

__all__ = [
    'FALLAHI_UPDATE_PERIOD_S',
    'DeflectionKF',
    'MeasurementError',
    'NeedleTrackerError',
    'PositionSensor',
    'TrackerConfigError',
    'interleave',
    'nees',
    'nis',
]
