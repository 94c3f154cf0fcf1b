"""needle_tracker: tip sensing for needle steering (ROS-free core).

Position sensor and constant-velocity Kalman filter (Fallahi §4.2), transverse B-mode image
generation at the probe plane, needle detection, the UKF on the needle kinematics, the 5-DOF
EM tracker model, and NEES/NIS consistency helpers.
"""

import importlib

# Names load on first use (PEP 562), so a node importing one submodule does not pay for the
# others: the imager node needs neither filterpy nor scipy.stats (about 40 MB of RSS).
_SOURCES = {
    'ConsistencyStats': 'consistency',
    'chi2_band': 'consistency',
    'Detection': 'detector',
    'detect_needle': 'detector',
    'EMReading': 'em',
    'EMSensor': 'em',
    'DetectorInputError': 'errors',
    'ImagingError': 'errors',
    'TrackerConfigError': 'errors',
    'ImageGeometry': 'geometry',
    'Frame': 'imaging',
    'ImagerParams': 'imaging',
    'UltrasoundImager': 'imaging',
    'DeflectionKF': 'kalman',
    'PositionSensor': 'sensors',
    'NeedleUKF': 'ukf',
}


def __getattr__(name: str):
    if name in _SOURCES:
        value = getattr(importlib.import_module(f'needle_tracker.{_SOURCES[name]}'), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'needle_tracker' has no attribute {name!r}")


__all__ = [
    'ConsistencyStats',
    'DeflectionKF',
    'Detection',
    'DetectorInputError',
    'EMReading',
    'EMSensor',
    'Frame',
    'ImageGeometry',
    'ImagerParams',
    'ImagingError',
    'NeedleUKF',
    'PositionSensor',
    'TrackerConfigError',
    'UltrasoundImager',
    'chi2_band',
    'detect_needle',
]
