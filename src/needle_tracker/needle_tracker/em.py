"""Electromagnetic (EM) tracker sensor model: a 5-DOF coil in the needle tip (Rucker §IX-A).

Rucker et al. close their loop on an NDI Aurora 5-DOF sensor coil embedded in
the needle tip. A single coil measures its position and the direction of its
axis, i.e. the tip tangent t = R e_z = R[:, 2]; the roll about the coil axis is
not observable (hence 5 DOF).

Noise model (defaults are typical specifications, not a calibration):

* NDI Aurora, planar field generator, "cube" measurement volume, 5-DOF
  sensor: 0.70 mm RMS position and 0.20 deg RMS orientation (NDI Aurora
  technical specifications; 6-DOF sensors: 0.48 mm / 0.30 deg; the "dome"
  volume: 1.10 mm / 0.20 deg), at an update rate of 40 Hz. The RMS values are
  of the 3-D position error and of the 2-D tilt of the axis, so the per-axis
  standard deviations are 0.70 / sqrt(3) = 0.40 mm and 0.20 / sqrt(2) =
  0.14 deg. Field distortion by metal near the field generator makes the real
  error larger and biased; this model is the good-field case.
* Position: p_meas = p + v, v ~ N(0, sigma_position^2 I3).
* Tangent: t_meas = exp([w]_x) t with a rotation vector w perpendicular to t,
  w ~ N(0, sigma_angle^2 I2) in the plane perpendicular to t (a rotation about
  t itself does not change t).

Units: metres, radians, seconds. Randomness only from the ``numpy.random.Generator``
passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_tracker.errors import TrackerConfigError

__all__ = [
    'AURORA_5DOF_ANGLE_RMS_RAD',
    'AURORA_5DOF_POSITION_RMS_M',
    'AURORA_RATE_HZ',
    'EMReading',
    'EMSensor',
    'perpendicular_basis',
    'rotate_tangent',
]

# NDI Aurora 5-DOF sensor, planar field generator, cube volume (typical specification).
AURORA_5DOF_POSITION_RMS_M = 0.70e-3  # 3-D RMS position error [m]
AURORA_5DOF_ANGLE_RMS_RAD = math.radians(0.20)  # RMS tilt of the coil axis [rad]
AURORA_RATE_HZ = 40.0
_SQRT3 = math.sqrt(3.0)
_SQRT2 = math.sqrt(2.0)


@dataclass(frozen=True)
class EMReading:
    """One 5-DOF EM reading.

    Attributes:
        position_m: Measured coil (tip) position (3,) [m] in the tissue frame.
        tangent: Measured coil axis, the tip tangent (3,), unit length.
        stamp_s: Time of the reading [s].
    """

    position_m: NDArray[np.float64]
    tangent: NDArray[np.float64]
    stamp_s: float


def perpendicular_basis(t: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Two unit vectors (3,), (3,) that with the unit vector t (3,) form a right-handed frame."""
    t = np.asarray(t, dtype=float)
    # Cross with the coordinate axis least aligned with t: well conditioned for any t.
    helper = np.zeros(3)
    helper[int(np.argmin(np.abs(t)))] = 1.0
    e1 = np.cross(t, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(t, e1)
    return e1, e2


def rotate_tangent(t: ArrayLike, w: ArrayLike) -> NDArray[np.float64]:
    """Rotate the unit vector t (3,) by the rotation vector w (3,) [rad] (Rodrigues)."""
    t = np.asarray(t, dtype=float)
    w = np.asarray(w, dtype=float)
    theta = float(np.linalg.norm(w))
    if theta < 1e-15:
        return t.copy()
    axis = w / theta
    # exp([w]_x) t = t cos + (axis x t) sin + axis (axis . t)(1 - cos)
    out = (
        t * math.cos(theta)
        + np.cross(axis, t) * math.sin(theta)
        + axis * float(axis @ t) * (1.0 - math.cos(theta))
    )
    return out / np.linalg.norm(out)


class EMSensor:
    """5-DOF EM tracker: noisy tip position and tip tangent.

    Args:
        sigma_position_m: Position noise standard deviation per axis [m]; default
            0.70 mm / sqrt(3) = 0.40 mm (Aurora 5-DOF cube volume, see the module doc).
        sigma_angle_rad: Standard deviation per perpendicular axis of the tangent's tilt
            [rad]; default 0.20 deg / sqrt(2) = 0.14 deg.
        rate_hz: Update rate [Hz] (Aurora: 40 Hz).
        rng: Source of all randomness.
        dropout_probability: Probability that a reading is missing (``measure`` returns None).

    Attributes:
        dropped: Number of readings that dropped out.
        count: Number of ``measure`` calls.
    """

    dim_z = 5  # 3 position + 2 tangent tilt angles

    def __init__(
        self,
        sigma_position_m: float = AURORA_5DOF_POSITION_RMS_M / _SQRT3,
        sigma_angle_rad: float = AURORA_5DOF_ANGLE_RMS_RAD / _SQRT2,
        rate_hz: float = AURORA_RATE_HZ,
        *,
        rng: np.random.Generator,
        dropout_probability: float = 0.0,
    ) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TrackerConfigError(f'rng must be a numpy.random.Generator, got {type(rng)}')
        for name, value in (
            ('sigma_position_m', sigma_position_m),
            ('sigma_angle_rad', sigma_angle_rad),
        ):
            if not math.isfinite(value) or value < 0.0:
                raise TrackerConfigError(f'{name} must be finite and >= 0, got {value}')
        if not math.isfinite(rate_hz) or rate_hz <= 0.0:
            raise TrackerConfigError(f'rate_hz must be > 0, got {rate_hz} Hz')
        if not 0.0 <= dropout_probability < 1.0:
            raise TrackerConfigError(
                f'dropout_probability must be in [0, 1), got {dropout_probability}'
            )
        self.sigma_position_m = float(sigma_position_m)
        self.sigma_angle_rad = float(sigma_angle_rad)
        self.rate_hz = float(rate_hz)
        self.dropout_probability = float(dropout_probability)
        self._rng = rng
        self.dropped = 0
        self.count = 0

    @property
    def period_s(self) -> float:
        """Time between readings [s]."""
        return 1.0 / self.rate_hz

    @property
    def covariance(self) -> NDArray[np.float64]:
        """Noise covariance (5, 5) of [position (3) [m], tangent tilt (2) [rad]]."""
        return np.diag([self.sigma_position_m**2] * 3 + [self.sigma_angle_rad**2] * 2)

    def measure(
        self, R: ArrayLike, p: ArrayLike, *, stamp_s: float | None = None
    ) -> EMReading | None:
        """One reading of the true tip pose; None if it dropped out.

        Args:
            R: True tip orientation (3, 3); only its third column (the tangent) is seen.
            p: True tip position (3,) [m].
            stamp_s: Time of the reading [s]; by default count * period_s.
        """
        R = np.asarray(R, dtype=float)
        p = np.asarray(p, dtype=float)
        if R.shape != (3, 3):
            raise TrackerConfigError(f'R must have shape (3, 3), got {R.shape}')
        if p.shape != (3,):
            raise TrackerConfigError(f'p must have shape (3,), got {p.shape}')
        if not (np.all(np.isfinite(R)) and np.all(np.isfinite(p))):
            raise TrackerConfigError('R and p must be finite')
        stamp = self.count * self.period_s if stamp_s is None else float(stamp_s)
        self.count += 1
        t = R[:, 2] / np.linalg.norm(R[:, 2])
        # All draws happen every call, so a seed gives the same noise whatever the dropouts.
        noise = self._rng.standard_normal(5)
        u = self._rng.random()
        if u < self.dropout_probability:
            self.dropped += 1
            return None
        e1, e2 = perpendicular_basis(t)
        w = self.sigma_angle_rad * (noise[3] * e1 + noise[4] * e2)
        return EMReading(
            position_m=p + self.sigma_position_m * noise[:3],
            tangent=rotate_tangent(t, w),
            stamp_s=stamp,
        )
