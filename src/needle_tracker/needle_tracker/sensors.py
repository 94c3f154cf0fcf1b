"""Sensor models that measure the needle tip position.

:class:`PositionSensor` is the simplest feedback of Fallahi §4.2: a tip position
every 0.05 s (20 Hz) with Gaussian noise, optionally dropping fixes (the
detector losing the needle). Image formation and detection come later; this
model stands in for them and for Rucker's EM tracker position channel.

Units: metres, seconds. Randomness only from the ``numpy.random.Generator``
passed in, so a scenario seed reproduces every measurement.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_tracker.errors import TrackerConfigError

__all__ = ['FALLAHI_UPDATE_PERIOD_S', 'PositionSensor', 'SampledSensor']

# Fallahi §4.2: "the needle tip position ... is updated every 0.05 sec".
FALLAHI_UPDATE_PERIOD_S = 0.05


def _axis_triplet(name: str, value: ArrayLike, *, allow_zero: bool) -> NDArray[np.float64]:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    bad = ~np.isfinite(arr) | (arr < 0.0) | ((arr == 0.0) & (not allow_zero))
    if np.any(bad):
        limit = '>= 0' if allow_zero else '> 0'
        raise TrackerConfigError(f'{name} must be finite and {limit} per axis, got {arr}')
    return arr


class SampledSensor:
    """What every sensor model here shares: readings at ``rate_hz``, each missing with
    ``dropout_probability``, all randomness from ``rng``; ``dropped`` counts the missing ones.

    Args:
        rate_hz: reading rate [Hz], > 0.
        rng: source of all randomness.
        dropout_probability: probability that a reading is missing, in [0, 1).

    Raises:
        TrackerConfigError: naming the argument and its limit.
    """

    def __init__(
        self, rate_hz: float, *, rng: np.random.Generator, dropout_probability: float
    ) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TrackerConfigError(f'rng must be a numpy.random.Generator, got {type(rng)}')
        if not np.isfinite(rate_hz) or rate_hz <= 0.0:
            raise TrackerConfigError(f'rate_hz must be > 0, got {rate_hz} Hz')
        if not 0.0 <= dropout_probability < 1.0:
            raise TrackerConfigError(
                f'dropout_probability must be in [0, 1), got {dropout_probability}'
            )
        self.rate_hz = float(rate_hz)
        self.dropout_probability = float(dropout_probability)
        self._rng = rng
        self.dropped = 0

    @property
    def period_s(self) -> float:
        """Time between readings [s]."""
        return 1.0 / self.rate_hz


class PositionSensor(SampledSensor):
    """Noisy tip position fixes: z = p_true + v, v ~ N(0, diag(sigma_m^2)).

    Args:
        sigma_m: Noise standard deviation per axis (x, y, z), shape (3,) or scalar [m].
        rate_hz: Measurement rate [Hz]; Fallahi's is 20 Hz.
        rng: Source of all randomness.
        dropout_probability: Probability that a fix is missing (``measure`` returns None).
    """

    def __init__(
        self,
        sigma_m: ArrayLike = (2e-4, 2e-4, 1e-4),
        rate_hz: float = 1.0 / FALLAHI_UPDATE_PERIOD_S,
        *,
        rng: np.random.Generator,
        dropout_probability: float = 0.0,
    ) -> None:
        super().__init__(rate_hz, rng=rng, dropout_probability=dropout_probability)
        self.sigma_m = _axis_triplet('sigma_m', sigma_m, allow_zero=True)

    @property
    def covariance_m2(self) -> NDArray[np.float64]:
        """Measurement noise covariance diag(sigma_m^2), shape (3, 3) [m^2]."""
        return np.diag(self.sigma_m**2)

    def measure(self, p_true: ArrayLike) -> NDArray[np.float64] | None:
        """One fix of the true tip position p_true (3,) [m]; None if it dropped out."""
        p = np.asarray(p_true, dtype=float)
        if p.shape != (3,):
            raise TrackerConfigError(f'p_true must have shape (3,), got {p.shape}')
        # Both draws happen every call, so the noise sequence of a seed is the same
        # whatever the dropout probability (runs with and without dropouts compare).
        noise = self._rng.standard_normal(3) * self.sigma_m
        u = self._rng.random()
        if u < self.dropout_probability:
            self.dropped += 1
            return None
        return p + noise
