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
* Position: p_meas = p + b(p) + v, v ~ N(0, sigma_position^2 I3) (white, or first-order
  Gauss-Markov with time constant jitter_tau_s: coloured jitter).
* Tangent: t_meas = exp([w]_x) t with a rotation vector w perpendicular to t,
  w ~ N(0, sigma_angle^2 I2) in the plane perpendicular to t (a rotation about
  t itself does not change t), plus the bias field's tilt.
* b(p): the static, position-dependent error of the set-up (field distortion, calibration
  residual), the same every time the coil passes a point (:class:`EMBiasField`). Hummel et al.
  (Med Phys 32(7) 2005) measured an Aurora's positional jitter as 0.14 mm against a relative
  error of 0.96 +- 0.68 mm over 50 mm: the accuracy figure is mostly this static field.

Readings come on the tracker's own clock (:class:`EMStream`): sample n is the coil pose at
t = n / rate_hz, delivered latency_s later (at the first control tick at or after that), so a
40 Hz sensor is exactly 40 Hz whatever the control tick.

Units: metres, radians, seconds. Randomness only from the ``numpy.random.Generator``
passed in.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_plant.kinematics import pose_arrays
from needle_tracker.errors import TrackerConfigError
from needle_tracker.sensors import SampledSensor

__all__ = [
    'AURORA_5DOF_ANGLE_RMS_RAD',
    'AURORA_5DOF_POSITION_RMS_M',
    'AURORA_JITTER_RMS_M',
    'AURORA_RATE_HZ',
    'EMBiasField',
    'EMReading',
    'EMSensor',
    'EMStream',
    'perpendicular_basis',
    'rotate_tangent',
]

# NDI Aurora 5-DOF sensor, planar field generator, cube volume (typical specification).
AURORA_5DOF_POSITION_RMS_M = 0.70e-3  # 3-D RMS position error [m]
AURORA_5DOF_ANGLE_RMS_RAD = math.radians(0.20)  # RMS tilt of the coil axis [rad]
AURORA_RATE_HZ = 40.0
#: Aurora positional jitter (3-D RMS), Hummel et al., Med Phys 32(7):2371, 2005
AURORA_JITTER_RMS_M = 0.14e-3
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


class EMSensor(SampledSensor):
    """5-DOF EM tracker: noisy tip position and tip tangent.

    Args:
        sigma_position_m: Position noise standard deviation per axis [m]; default
            0.70 mm / sqrt(3) = 0.40 mm (Aurora 5-DOF cube volume, see the module doc).
        sigma_angle_rad: Standard deviation per perpendicular axis of the tangent's tilt
            [rad]; default 0.20 deg / sqrt(2) = 0.14 deg.
        rate_hz: Update rate [Hz] (Aurora: 40 Hz).
        rng: Source of all randomness.
        dropout_probability: Probability that a reading is missing (``measure`` returns None).
        jitter_tau_s: 0: white noise; > 0: first-order Gauss-Markov noise with this time
            constant [s] (same variance), advanced by the time between readings.
        bias: the set-up's static error field, or None.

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
        jitter_tau_s: float = 0.0,
        bias: EMBiasField | None = None,
    ) -> None:
        super().__init__(rate_hz, rng=rng, dropout_probability=dropout_probability)
        for name, value in (
            ('sigma_position_m', sigma_position_m),
            ('sigma_angle_rad', sigma_angle_rad),
        ):
            if not math.isfinite(value) or value < 0.0:
                raise TrackerConfigError(f'{name} must be finite and >= 0, got {value}')
        if not math.isfinite(jitter_tau_s) or jitter_tau_s < 0.0:
            raise TrackerConfigError(f'jitter_tau_s must be >= 0 s, got {jitter_tau_s}')
        self.sigma_position_m = float(sigma_position_m)
        self.sigma_angle_rad = float(sigma_angle_rad)
        self.jitter_tau_s = float(jitter_tau_s)
        self.bias = bias
        self._noise: NDArray[np.float64] | None = None  # Gauss-Markov state (5,), unit variance
        self._last_stamp: float | None = None
        self.count = 0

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
        R, p = pose_arrays(R, p, error=TrackerConfigError)
        stamp = self.count * self.period_s if stamp_s is None else float(stamp_s)
        self.count += 1
        t = R[:, 2] / np.linalg.norm(R[:, 2])
        # All draws happen every call, so a seed gives the same noise whatever the dropouts.
        fresh = self._rng.standard_normal(5)
        u = self._rng.random()
        if self.jitter_tau_s > 0.0:
            if self._noise is None or self._last_stamp is None:
                noise = fresh
            else:
                # first-order Gauss-Markov: unit variance kept, correlation exp(-dt / tau)
                a = math.exp(-max(stamp - self._last_stamp, 0.0) / self.jitter_tau_s)
                noise = a * self._noise + math.sqrt(1.0 - a * a) * fresh
            self._noise = noise
        else:
            noise = fresh
        self._last_stamp = stamp
        if u < self.dropout_probability:
            self.dropped += 1
            return None
        e1, e2 = perpendicular_basis(t)
        w = self.sigma_angle_rad * (noise[3] * e1 + noise[4] * e2)
        pos = p + self.sigma_position_m * noise[:3]
        if self.bias is not None:
            db, dw = self.bias.at(p)
            pos = pos + db
            w = w + (dw - float(dw @ t) * t)  # the bias tilt, perpendicular to the axis
        return EMReading(position_m=pos, tangent=rotate_tangent(t, w), stamp_s=stamp)


class EMBiasField:
    """The set-up's static EM error: a smooth random field of position offset and axis tilt.

    A squared-exponential Gaussian field of correlation length ``length_m`` synthesised with
    random Fourier features, seeded once per set-up (the same field for every trial in it):
    b_c(p) = sigma sqrt(2 / M) sum_j a_cj cos(k_j . p + phi_j), k_j ~ N(0, I / length^2).
    For two points a distance d apart the per-axis RMS difference is
    sigma sqrt(2 (1 - exp(-d^2 / (2 length^2)))).

    Args:
        sigma_m: RMS position offset per axis [m].
        angle_sigma_rad: RMS tilt of the coil axis per perpendicular axis [rad].
        length_m: correlation length [m].
        rng: the field's generator (``default_rng([seed, RNG_STREAM_EM_FIELD])``).
        features: number of Fourier features.
    """

    def __init__(
        self,
        sigma_m: float,
        angle_sigma_rad: float,
        length_m: float,
        rng: np.random.Generator,
        features: int = 48,
    ) -> None:
        for name, v in (('sigma_m', sigma_m), ('angle_sigma_rad', angle_sigma_rad)):
            if not math.isfinite(v) or v < 0.0:
                raise TrackerConfigError(f'EM bias {name} must be >= 0, got {v}')
        if not math.isfinite(length_m) or length_m <= 0.0:
            raise TrackerConfigError(f'EM bias length_m must be > 0 m, got {length_m}')
        m = int(features)
        self._k = rng.normal(0.0, 1.0 / length_m, size=(m, 3))
        self._phi = rng.uniform(0.0, 2.0 * math.pi, size=m)
        a = rng.normal(0.0, 1.0, size=(6, m)) * math.sqrt(2.0 / m)
        a[:3] *= sigma_m
        # a rotation vector with 3 components, of which the 2 perpendicular to the axis act:
        # scale so each perpendicular component has RMS angle_sigma_rad
        a[3:] *= angle_sigma_rad
        self._amp = a
        self.sigma_m = float(sigma_m)
        self.angle_sigma_rad = float(angle_sigma_rad)
        self.length_m = float(length_m)

    def at(self, p: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(position offset (3,) [m], tilt rotation vector (3,) [rad]) at p (3,) [m]."""
        c = np.cos(self._k @ np.asarray(p, dtype=float) + self._phi)
        v = self._amp @ c
        return v[:3], v[3:]


class EMStream:
    """A sensor on its own clock: readings at t = n / rate_hz, each delivered latency_s later.

    The tracker calls :meth:`push` on every control tick with the tick's true coil pose; the
    pose at a sample time between two ticks is interpolated (position linearly, the tangent
    by normalised linear interpolation: ticks are 10 ms apart, the tip moves micrometres).

    Args:
        sensor: the noise model.
        latency_s: delivery delay after the sample time [s].
        t0_s: time of the first tick (sample 0 is the first sample at or after it).
    """

    def __init__(self, sensor: EMSensor, latency_s: float = 0.0, t0_s: float = 0.0) -> None:
        if not math.isfinite(latency_s) or latency_s < 0.0:
            raise TrackerConfigError(f'EM latency_s must be >= 0 s, got {latency_s}')
        self.sensor = sensor
        self.latency_s = float(latency_s)
        self._next = math.ceil(t0_s * sensor.rate_hz - 1e-9)
        self._buffer: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]] = []

    def push(self, t_s: float, p: ArrayLike, R: ArrayLike) -> list[EMReading | None]:
        """Record the pose of tick t_s; return the readings (None: dropped) that arrive by t_s."""
        p = np.asarray(p, dtype=float)
        R = np.asarray(R, dtype=float)
        self._buffer.append((float(t_s), p.copy(), R[:, 2].copy()))
        out: list[EMReading | None] = []
        rate = self.sensor.rate_hz
        while True:
            t_sample = self._next / rate
            # delivered at the first tick at or after t_sample + latency (1 ns slack)
            if t_sample + self.latency_s > t_s + 1e-9:
                break
            pose = self._at(t_sample)
            if pose is None:  # before the first tick: nothing to measure
                self._next += 1
                continue
            p_s, t_vec = pose
            out.append(self.sensor.measure(_frame_with_axis(t_vec), p_s, stamp_s=t_sample))
            self._next += 1
        # keep what later samples can still need
        keep_from = self._next / rate - 1e-9
        while len(self._buffer) > 2 and self._buffer[1][0] <= keep_from:
            self._buffer.pop(0)
        return out

    def _at(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        buf = self._buffer
        if not buf or t < buf[0][0] - 1e-9:
            return None
        for (t0, p0, a0), (t1, p1, a1) in itertools.pairwise(buf):
            if t0 - 1e-9 <= t <= t1 + 1e-9:
                w = 0.0 if t1 == t0 else min(max((t - t0) / (t1 - t0), 0.0), 1.0)
                axis = (1.0 - w) * a0 + w * a1
                return (1.0 - w) * p0 + w * p1, axis / np.linalg.norm(axis)
        _t_last, p_last, a_last = buf[-1]
        return p_last, a_last


def _frame_with_axis(t: NDArray[np.float64]) -> NDArray[np.float64]:
    """A rotation whose third column is the unit vector t (the coil sees only its axis)."""
    e1, e2 = perpendicular_basis(t)
    return np.column_stack([e1, e2, t])
