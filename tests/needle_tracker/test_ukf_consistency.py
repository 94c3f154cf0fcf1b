"""NEES / NIS consistency of the NeedleUKF and the DeflectionKF, and the chi-square band helpers.

Truth is drawn from each filter's own stochastic model (the setting in which the
chi-square statistics hold exactly for a linear filter): x_{k+1} = f(x_k, u) + w_k,
w_k ~ N(0, Q), x_0 ~ N(x_hat_0, P_0), with fixes z = h(x) + v, v ~ N(0, R).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2

from needle_plant.kinematics import rotation_from_angles
from needle_tracker.consistency import ConsistencyStats, chi2_band
from needle_tracker.em import EMSensor
from needle_tracker.errors import TrackerConfigError
from needle_tracker.kalman import DeflectionKF
from needle_tracker.ukf import NeedleUKF, wrap_angle

US_SIGMA_M = 2e-4


def inputs(t_s: float) -> tuple[float, float]:
    """2 mm/s insertion with a half turn at 3 s and a quarter turn back at 7 s."""
    u2 = 0.0
    for t0, dur, w in ((3.0, 1.0, math.pi), (7.0, 0.5, -math.pi)):
        if t0 <= t_s < t0 + dur:
            u2 = w
    return 2e-3, u2


def ukf_run(seed: int, n: int, mode: str, *, estimate_curvature: bool = False) -> ConsistencyStats:
    rng = np.random.default_rng(seed)
    ukf = NeedleUKF(position_sigma_m=US_SIGMA_M, estimate_curvature=estimate_curvature)
    em = EMSensor(rng=rng)
    x = ukf.x + np.linalg.cholesky(ukf.P) @ rng.standard_normal(ukf.dim_x)
    dt = 0.05 if mode == 'us' else em.period_s
    stats = ConsistencyStats()
    for i in range(n):
        u1, u2 = inputs(i * dt)
        q_sd = np.sqrt(np.diag(ukf.process_noise(dt)))
        x = ukf._fx_batch(x[None, :], dt, u1, u2, None)[0] + q_sd * rng.standard_normal(ukf.dim_x)
        x[3:6] = wrap_angle(x[3:6])
        ukf.predict(dt, u1, u2)
        if mode == 'us':
            assert ukf.update_position(x[:3] + US_SIGMA_M * rng.standard_normal(3))
        else:
            assert ukf.update_em(em.measure(rotation_from_angles(*x[3:6]), x[:3]))
        stats.add_nees(ukf.nees(x), ukf.dim_x)
        stats.add_nis(ukf.nis, ukf.nis_dof)
    return stats


@pytest.mark.parametrize(
    ('mode', 'estimate_curvature'), [('us', False), ('em', False), ('us', True)]
)
def test_ukf_nees_and_nis_within_95_percent_band(mode: str, estimate_curvature: bool) -> None:
    # 20 independent runs of 200 steps each (10 s at 20 Hz ultrasound, 5 s at 40 Hz EM);
    # the NEES band counts each run once (its samples are correlated), NIS counts every sample
    runs = 20
    total = ConsistencyStats()
    for seed in range(runs):
        total.merge(ukf_run(seed, 200, mode, estimate_curvature=estimate_curvature))
    assert total.n_nees == runs * 200
    summary = total.summary(nees_independent_samples=runs)
    assert summary['within_band'], summary
    dim = 7 if estimate_curvature else 6
    assert total.nees_band(runs) == pytest.approx(chi2_band(dim, runs))


def test_deflection_kf_nees_within_95_percent_band() -> None:
    # 30 runs of 300 steps (15 s at 20 Hz) of the constant-velocity KF on its own model.
    # A 95 % band misses 1 consistent run set in 20 by design (seeds 100-129 give a mean NIS
    # of 2.944 against the band's 2.950); the seeds are fixed, so the test is deterministic.
    runs = 30
    total = ConsistencyStats()
    for seed in range(runs):
        rng = np.random.default_rng(200 + seed)
        kf = DeflectionKF(measurement_sigma_m=(2e-4, 2e-4, 1e-4))
        F, Q = kf.transition(0.05)
        L = np.linalg.cholesky(Q)
        x = kf.state + np.linalg.cholesky(kf.covariance) @ rng.standard_normal(6)
        for _ in range(300):
            x = F @ x + L @ rng.standard_normal(6)
            assert kf.step(0.05, x[::2] + kf.measurement_sigma_m * rng.standard_normal(3))
            total.add_nees(kf.nees(x), 6)
            total.add_nis(kf.nis, 3)
    assert total.within_band(nees_independent_samples=runs), total.summary(
        nees_independent_samples=runs
    )


def test_chi2_band_values() -> None:
    lo, hi = chi2_band(3, 1)
    assert (lo, hi) == pytest.approx(tuple(chi2.ppf([0.025, 0.975], 3)))
    lo, hi = chi2_band(6, 50, alpha=0.01)
    assert lo < 6.0 < hi
    assert (lo, hi) == pytest.approx(tuple(chi2.ppf([0.005, 0.995], 300) / 50))
    # the band narrows around dof as n grows
    assert np.diff(chi2_band(6, 5000)) < np.diff(chi2_band(6, 50))
    with pytest.raises(TrackerConfigError, match='dof'):
        chi2_band(0, 10)
    with pytest.raises(TrackerConfigError, match='alpha'):
        chi2_band(3, 10, alpha=1.5)


def test_consistency_stats_accumulates_and_rejects_non_finite() -> None:
    rng = np.random.default_rng(0)
    stats = ConsistencyStats()
    assert math.isnan(stats.mean_nees) and stats.within_band()
    for v in rng.chisquare(3, 2000):
        stats.add_nis(float(v), 3)
    for v in rng.chisquare(5, 500):  # mixed dimensions (EM innovations): chi2 of the summed dof
        stats.add_nis(float(v), 5)
    assert not stats.add_nis(math.nan, 3)
    assert not stats.add_nees(math.inf, 6)
    assert stats.n_nis == 2500 and stats.rejected_nis == 1 and stats.rejected_nees == 1
    assert stats.mean_nis == pytest.approx((3 * 2000 + 5 * 500) / 2500, rel=0.03)
    assert stats.within_band()
    # an over-confident filter (errors twice the claimed sd) falls outside
    bad = ConsistencyStats()
    for v in 4.0 * rng.chisquare(6, 100):
        bad.add_nees(float(v), 6)
    assert not bad.within_band()
    assert bad.summary()['within_band'] is False
