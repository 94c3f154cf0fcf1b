"""needle_tracker: tip sensing for needle steering (ROS-free core).

Position sensor and constant-velocity Kalman filter (Fallahi §4.2), transverse B-mode image
generation at the probe plane, needle detection, the UKF on the needle kinematics, the 5-DOF
EM tracker model, and NEES/NIS consistency helpers.
"""

from needle_tracker.consistency import ConsistencyStats, chi2_band
from needle_tracker.detector import Detection, detect_needle
from needle_tracker.em import EMReading, EMSensor
from needle_tracker.errors import DetectorInputError, ImagingError, TrackerConfigError
from needle_tracker.geometry import ImageGeometry
from needle_tracker.imaging import Frame, ImagerParams, UltrasoundImager
from needle_tracker.kalman import DeflectionKF
from needle_tracker.sensors import PositionSensor
from needle_tracker.ukf import NeedleUKF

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
