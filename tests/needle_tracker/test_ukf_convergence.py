"""NeedleUKF: process model, full-pose convergence from position and EM fixes, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import unscented_transform

from needle_plant.kinematics import (
    angles_from_rotation,
    fallahi_rates,
    rotation_from_angles,
    step_exact,
)
from needle_tracker.em import EMReading, EMSensor
from needle_tracker.errors import TrackerConfigError
from needle_tracker.ukf import (
    NeedleUKF,
    _residual_x,
    _state_mean,
    _unscented_transform,
    orientation_error_rad,
    state_from_pose,
    tangent_chart,
    wrap_angle,
)

K_TRUE = 2.5  # 1/m, Fallahi's tissue band 2.4-2.7 1/m
SPEED_MPS = 2e-3
US_SIGMA_M = 2e-4
# true initial orientation: 3 deg yaw/pitch and 20 deg roll away from the filter's guess (0, 0, 0)
TRUE_ANGLES0 = (math.radians(3.0), math.radians(-3.0), math.radians(20.0))


def inputs(t_s: float) -> tuple[float, float]:
    """Constant insertion with three axial rotations (half turn, quarter turn back, half turn)."""
    u2 = 0.0
    for t0, dur, w in ((8.0, 1.0, math.pi), (20.0, 0.5, -math.pi), (30.0, 1.0, math.pi)):
        if t0 <= t_s < t0 + dur:
            u2 = w
    return SPEED_MPS, u2


def tilt_and_roll_error_deg(R_est: np.ndarray, R_true: np.ndarray) -> tuple[float, float]:
    """Angle between the tangents and the remaining roll about the tangent [deg]."""
    tilt = math.degrees(math.acos(np.clip(R_est[:, 2] @ R_true[:, 2], -1.0, 1.0)))
    dR = R_est.T @ R_true
    roll = math.degrees(abs(math.atan2(dR[1, 0] - dR[0, 1], dR[0, 0] + dR[1, 1])))
    return tilt, roll


def simulate(seed: int, mode: str, duration_s: float, **ukf_kwargs) -> dict[str, np.ndarray]:
    """Seeded insertion (truth from step_exact, known inputs) tracked by a NeedleUKF."""
    rng = np.random.default_rng(seed)
    R = rotation_from_angles(*TRUE_ANGLES0)
    p = np.zeros(3)
    ukf = NeedleUKF(position_sigma_m=US_SIGMA_M, **ukf_kwargs)
    em = EMSensor(rng=rng)
    dt = 0.05 if mode == 'us' else em.period_s  # 20 Hz ultrasound, 40 Hz Aurora
    n = round(duration_s / dt)
    out = {k: np.empty(n) for k in ('orient', 'tilt', 'roll', 'roll_sd')}
    out['pos_err'] = np.empty((n, 3))
    out['raw_err'] = np.empty((n, 3))
    for i in range(n):
        u1, u2 = inputs(i * dt)
        R, p = step_exact(R, p, u1, u2, K_TRUE, dt)
        ukf.predict(dt, u1, u2)
        if mode == 'us':
            z = p + US_SIGMA_M * rng.standard_normal(3)
            assert ukf.update_position(z)
        else:
            reading = em.measure(R, p)
            z = reading.position_m
            assert ukf.update_em(reading)
        out['raw_err'][i] = z - p
        out['pos_err'][i] = ukf.position - p
        out['orient'][i] = math.degrees(orientation_error_rad(ukf.rotation, R))
        out['tilt'][i], out['roll'][i] = tilt_and_roll_error_deg(ukf.rotation, R)
        out['roll_sd'][i] = math.degrees(math.sqrt(ukf.P[5, 5]))
    out['k_hat'] = np.array(ukf.curvature_estimate_per_m)
    out['dt'] = np.array(dt)
    return out


def rms(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(a**2, axis=0))


# -- process model ------------------------------------------------------------------------
def test_process_model_is_the_plant_step() -> None:
    ukf = NeedleUKF()
    R0 = rotation_from_angles(0.1, -0.05, 2.0)
    p0 = np.array([1e-3, -2e-3, 3e-2])
    X = np.stack([state_from_pose(R0, p0)] * 2)
    out = ukf._fx_batch(X, 0.4, 2e-3, 1.5, 3.0)
    R1, p1 = step_exact(R0, p0, 2e-3, 1.5, 3.0, 0.4)
    np.testing.assert_allclose(out[0], state_from_pose(R1, p1), rtol=0, atol=1e-14)
    np.testing.assert_allclose(rotation_from_angles(*out[1, 3:]), R1, atol=1e-14)


def test_process_model_matches_fallahi_eq1_rates() -> None:
    ukf = NeedleUKF()
    x = np.array([1e-3, -2e-3, 3e-2, 0.2, -0.1, 0.7])
    h = 1e-5
    fwd = ukf._fx_batch(
        x[None],
        h,
        2e-3,
        0.3,
        2.5,
    )[0]
    back = ukf._fx_batch(x[None], 0.0, 2e-3, 0.3, 2.5)[0]
    np.testing.assert_allclose(back, x, atol=1e-15)
    # one-sided difference: O(h) error against Fallahi eq. (1)
    rates = (fwd - x) / h
    np.testing.assert_allclose(rates, fallahi_rates(x, 2e-3, 0.3, 2.5), rtol=1e-4, atol=1e-9)


def test_vectorised_unscented_transform_agrees_with_filterpy_to_1e12() -> None:
    rng = np.random.default_rng(3)
    ukf = NeedleUKF(initial_angles_rad=(0.0, 0.0, 3.1))  # roll sigma points straddle +-pi
    sigmas = ukf.points.sigma_points(ukf.ukf.x, ukf.ukf.P)
    sigmas[:, 5] = wrap_angle(sigmas[:, 5])
    Q = np.diag(rng.random(6)) * 1e-6
    x_ref, P_ref = unscented_transform(
        sigmas, ukf.points.Wm, ukf.points.Wc, Q, _state_mean, _residual_x
    )
    x_new, P_new = _unscented_transform(
        sigmas, ukf.points.Wm, ukf.points.Wc, Q, _state_mean, _residual_x
    )
    np.testing.assert_allclose(x_new, x_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(P_new, P_ref, rtol=0, atol=1e-12)
    # circular mean near the wrap: gamma stays at 3.1 rad, not ~0
    assert abs(wrap_angle(x_new[5] - 3.1)) < 1e-9


def test_tangent_chart_is_angle_preserving() -> None:
    t0, e1, e2 = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    t = np.array([math.sin(0.3) * math.cos(1.0), math.sin(0.3) * math.sin(1.0), math.cos(0.3)])
    c = tangent_chart(t, t0, e1, e2)
    np.testing.assert_allclose(c, 0.3 * np.array([math.cos(1.0), math.sin(1.0)]), atol=1e-14)
    np.testing.assert_allclose(tangent_chart(t0, t0, e1, e2), [0.0, 0.0], atol=0)


# -- convergence from a wrong initial guess -----------------------------------------------
@pytest.mark.parametrize('seed', [1, 2])
def test_full_pose_from_ultrasound_position_fixes_alone(seed: int) -> None:
    # 40 s at 2 mm/s (80 mm, 800 fixes of 0.2 mm at 20 Hz), k = 2.5 1/m, three axial rotations
    out = simulate(seed, 'us', 40.0)
    assert out['orient'][0] > 15.0  # the filter really starts 20 deg off in roll
    last = slice(-100, None)  # the last 5 s
    # roll is weakly observable (a roll error delta shows as k s^2 delta / 2 of lateral error)
    assert out['roll'][last].mean() < 5.0, out['roll'][last].mean()
    assert out['tilt'][last].mean() < 0.5, out['tilt'][last].mean()
    assert np.all(out['roll'][last] < 3.0 * out['roll_sd'][last] + 0.5)
    half = slice(len(out['orient']) // 2, None)
    assert np.all(rms(out['pos_err'][half]) < 0.5 * rms(out['raw_err'][half]))
    assert np.all(rms(out['pos_err'][half]) < US_SIGMA_M)


@pytest.mark.parametrize('seed', [1, 2])
def test_full_pose_from_em_readings(seed: int) -> None:
    # 20 s of Aurora-like 5-DOF readings at 40 Hz (0.40 mm, 0.14 deg per axis)
    out = simulate(seed, 'em', 20.0)
    last = slice(-200, None)  # the last 5 s
    assert out['roll'][last].mean() < 2.5, out['roll'][last].mean()
    assert out['tilt'][last].mean() < 0.15, out['tilt'][last].mean()
    half = slice(len(out['orient']) // 2, None)
    assert np.all(rms(out['pos_err'][half]) < 0.5 * rms(out['raw_err'][half]))


def test_curvature_is_estimated_online() -> None:
    out = simulate(1, 'em', 20.0, curvature_per_m=2.0, estimate_curvature=True)
    assert abs(float(out['k_hat']) - K_TRUE) < 0.1, out['k_hat']
    assert out['roll'][-200:].mean() < 2.5


# -- lost fixes and bad input -------------------------------------------------------------
def test_lost_fixes_predict_only_and_covariance_grows() -> None:
    ukf = NeedleUKF(lost_after_s=0.5)
    for _ in range(40):
        ukf.predict(0.05, SPEED_MPS, 0.0)
        ukf.update_position(ukf.position)
    assert not ukf.lost
    traces = []
    for _ in range(20):
        ukf.predict(0.05, SPEED_MPS, 0.0)
        assert not ukf.update_position(None)
        traces.append(np.trace(ukf.P[:3, :3]))
    assert np.all(np.diff(traces) > 0.0)
    assert ukf.lost
    assert ukf.update_position(ukf.position)
    assert not ukf.lost


def test_bad_measurements_are_counted_not_raised() -> None:
    ukf = NeedleUKF(gate_nis=16.3)
    ukf.predict(0.05, SPEED_MPS, 0.0)
    x_before = ukf.x
    assert not ukf.update_position([np.nan, 0.0, 0.0])
    assert not ukf.update_position(np.zeros(2))
    assert not ukf.update_position(np.zeros(3), R_meas=-np.eye(3))
    assert not ukf.update_position([0.0, 0.05, 0.0])  # 50 mm off: gated
    bad_tangent = EMReading(np.zeros(3), np.array([0.0, 0.0, 3.0]), 0.0)
    assert not ukf.update_em(bad_tangent)
    assert ukf.rejected == 5
    assert 'gate' in ukf.last_rejection or 'unit' in ukf.last_rejection
    np.testing.assert_array_equal(ukf.x, x_before)
    assert ukf.update_position(ukf.position + 1e-4)
    assert ukf.accepted == 1 and ukf.nis_dof == 3 and np.isfinite(ukf.nis)


def test_consecutive_updates_without_predict() -> None:
    # two fixes of one epoch equal one fix with half the variance (linear h: exact)
    a = NeedleUKF()
    b = NeedleUKF()
    z = np.array([1e-4, -2e-4, 3e-4])
    R = np.diag([4e-8, 4e-8, 1e-8])
    a.update_position(z, R)
    a.update_position(z, R)
    b.update_position(z, R / 2.0)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-9, atol=1e-18)


def test_config_errors_name_the_value() -> None:
    with pytest.raises(TrackerConfigError, match='curvature_per_m'):
        NeedleUKF(curvature_per_m=-1.0)
    with pytest.raises(TrackerConfigError, match='initial_angle_sigma_rad'):
        NeedleUKF(initial_angle_sigma_rad=(0.1, 0.1))
    with pytest.raises(TrackerConfigError, match='dt'):
        NeedleUKF().predict(-0.1, SPEED_MPS, 0.0)
    with pytest.raises(TrackerConfigError, match='x_true'):
        NeedleUKF().nees(np.zeros(4))


def test_initial_rotation_and_accessors() -> None:
    R0 = rotation_from_angles(0.1, 0.2, -2.5)
    ukf = NeedleUKF(initial_rotation=R0, estimate_curvature=True, curvature_per_m=2.2)
    np.testing.assert_allclose(ukf.rotation, R0, atol=1e-14)
    np.testing.assert_allclose(ukf.angles, angles_from_rotation(R0), atol=1e-14)
    np.testing.assert_allclose(ukf.tangent, R0[:, 2], atol=1e-14)
    assert ukf.dim_x == 7 and ukf.P.shape == (7, 7)
    assert ukf.curvature_estimate_per_m == pytest.approx(2.2)
    assert ukf.nees(ukf.x) == 0.0
