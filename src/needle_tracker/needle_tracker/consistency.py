"""Filter consistency: NEES / NIS averages and their chi-square acceptance bands.

For a consistent filter (Bar-Shalom, Li and Kirubarajan, *Estimation with
Applications to Tracking and Navigation*, §5.4) the NEES e = x~^T P^-1 x~ is
chi2(dim_x) and the NIS y^T S^-1 y is chi2(dim_z). The sum of n independent
samples is chi2(n dof), so the average lies with probability 1 - alpha in

    [chi2.ppf(alpha/2, n dof) / n,  chi2.ppf(1 - alpha/2, n dof) / n].

Samples of one run are not independent (the estimation error is correlated
over the filter's time constant; innovations of a consistent filter are
white, so NIS samples are). For NEES, average over independent runs, or count
each run once when forming the band (:meth:`ConsistencyStats.within_band`
with ``independent_samples``): the time average of a run has a smaller
variance than one sample, so that band is conservative.

Samples with mixed dimensions (e.g. 3-D ultrasound and 5-D EM innovations) are
handled by summing the dimensions: the sum is chi2(sum of dof).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2

from needle_tracker.errors import TrackerConfigError

__all__ = ['ConsistencyStats', 'chi2_band']


def chi2_band(dof: int, n: int, alpha: float = 0.05) -> tuple[float, float]:
    """Two-sided (1 - alpha) band (lo, hi) of the average of n independent chi2(dof) samples."""
    if dof <= 0 or n <= 0:
        raise TrackerConfigError(f'chi2_band needs dof > 0 and n > 0, got dof={dof}, n={n}')
    if not 0.0 < alpha < 1.0:
        raise TrackerConfigError(f'alpha must be in (0, 1), got {alpha}')
    total = dof * n
    lo, hi = chi2.ppf([alpha / 2.0, 1.0 - alpha / 2.0], total)
    return float(lo / n), float(hi / n)


@dataclass
class _Series:
    values: list[float] = field(default_factory=list)
    dofs: list[int] = field(default_factory=list)
    rejected: int = 0

    def add(self, value: float, dof: int) -> bool:
        if dof <= 0:
            raise TrackerConfigError(f'dof must be > 0, got {dof}')
        if not math.isfinite(value) or value < 0.0:
            self.rejected += 1
            return False
        self.values.append(float(value))
        self.dofs.append(int(dof))
        return True

    @property
    def n(self) -> int:
        return len(self.values)

    @property
    def mean(self) -> float:
        return float(np.mean(self.values)) if self.values else math.nan

    def band(self, alpha: float, independent: int | None) -> tuple[float, float]:
        if not self.values:
            return math.nan, math.nan
        n = self.n if independent is None else int(independent)
        mean_dof = float(np.mean(self.dofs))
        # The sum of the n samples is chi2(sum dof); the band is for the average.
        lo, hi = chi2.ppf([alpha / 2.0, 1.0 - alpha / 2.0], mean_dof * n)
        return float(lo / n), float(hi / n)


class ConsistencyStats:
    """Accumulates NEES and NIS samples of a run (or of several runs).

    Args:
        alpha: Two-sided significance of the bands (0.05: the 95 % band).

    Non-finite or negative samples are not averaged; they are counted in
    ``rejected_nees`` / ``rejected_nis``.
    """

    def __init__(self, alpha: float = 0.05) -> None:
        if not 0.0 < alpha < 1.0:
            raise TrackerConfigError(f'alpha must be in (0, 1), got {alpha}')
        self.alpha = float(alpha)
        self._nees = _Series()
        self._nis = _Series()

    def add_nees(self, value: float, dof: int) -> bool:
        """Add one NEES sample of a dof-dimensional state; False if it was not finite."""
        return self._nees.add(value, dof)

    def add_nis(self, value: float, dof: int) -> bool:
        """Add one NIS sample of a dof-dimensional innovation; False if it was not finite."""
        return self._nis.add(value, dof)

    def merge(self, other: ConsistencyStats) -> None:
        """Append the samples of another run."""
        for mine, theirs in ((self._nees, other._nees), (self._nis, other._nis)):
            mine.values.extend(theirs.values)
            mine.dofs.extend(theirs.dofs)
            mine.rejected += theirs.rejected

    @property
    def n_nees(self) -> int:
        """Number of NEES samples."""
        return self._nees.n

    @property
    def n_nis(self) -> int:
        """Number of NIS samples."""
        return self._nis.n

    @property
    def rejected_nees(self) -> int:
        """Number of non-finite NEES samples left out."""
        return self._nees.rejected

    @property
    def rejected_nis(self) -> int:
        """Number of non-finite NIS samples left out."""
        return self._nis.rejected

    @property
    def mean_nees(self) -> float:
        """Average NEES (nan without samples); expect the state dimension."""
        return self._nees.mean

    @property
    def mean_nis(self) -> float:
        """Average NIS (nan without samples); expect the measurement dimension."""
        return self._nis.mean

    def nees_band(self, independent_samples: int | None = None) -> tuple[float, float]:
        """Band of the average NEES; ``independent_samples`` (default: all) as independent."""
        return self._nees.band(self.alpha, independent_samples)

    def nis_band(self, independent_samples: int | None = None) -> tuple[float, float]:
        """Band of the average NIS; ``independent_samples`` (default: all) as independent."""
        return self._nis.band(self.alpha, independent_samples)

    def within_band(
        self,
        *,
        nees_independent_samples: int | None = None,
        nis_independent_samples: int | None = None,
    ) -> bool:
        """True if every series with samples has its average inside its band.

        Args:
            nees_independent_samples: How many independent NEES samples the average holds
                (e.g. the number of runs); None takes every sample as independent.
            nis_independent_samples: The same for NIS (innovations are white: None is right).
        """
        ok = True
        for series, band in (
            (self._nees, self.nees_band(nees_independent_samples)),
            (self._nis, self.nis_band(nis_independent_samples)),
        ):
            if series.n:
                ok = ok and band[0] <= series.mean <= band[1]
        return ok

    def summary(
        self,
        *,
        nees_independent_samples: int | None = None,
        nis_independent_samples: int | None = None,
    ) -> dict[str, float | int | bool | list[float]]:
        """JSON-ready figures: means, bands, counts and the verdict."""
        return {
            'alpha': self.alpha,
            'n_nees': self.n_nees,
            'mean_nees': self.mean_nees,
            'nees_band': list(self.nees_band(nees_independent_samples)),
            'rejected_nees': self.rejected_nees,
            'n_nis': self.n_nis,
            'mean_nis': self.mean_nis,
            'nis_band': list(self.nis_band(nis_independent_samples)),
            'rejected_nis': self.rejected_nis,
            'within_band': self.within_band(
                nees_independent_samples=nees_independent_samples,
                nis_independent_samples=nis_independent_samples,
            ),
        }
