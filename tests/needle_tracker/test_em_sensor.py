"""EM tracker (5-DOF Aurora-like coil) sensor model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from needle_plant.kinematics import rotation_from_angles
from needle_tracker.em import (
    AURORA_5DOF_ANGLE_RMS_RAD,
    AURORA_5DOF_POSITION_RMS_M,
    EMSensor,
    perpendicular_basis,
    rotate_tangent,
)
from needle_tracker.errors import TrackerConfigError

R_TRUE = rotation_from_angles(0.3, -0.2, 1.1)
P_TRUE = np.array([1e-3, -2e-3, 4e-2])


def readings(seed: int, n: int, **kwargs) -> list:
    sensor = EMSensor(rng=np.random.default_rng(seed), **kwargs)
    return [sensor.measure(R_TRUE, P_TRUE) for _ in range(n)]


def test_defaults_are_the_aurora_5dof_specification() -> None:
    sensor = EMSensor(rng=np.random.default_rng(0))
    assert sensor.rate_hz == 40.0 and sensor.period_s == 0.025
    # per-axis sigmas reproduce the spec's 3-D / 2-D RMS figures (0.70 mm, 0.20 deg)
    assert math.sqrt(3.0) * sensor.sigma_position_m == pytest.approx(AURORA_5DOF_POSITION_RMS_M)
    assert math.sqrt(2.0) * sensor.sigma_angle_rad == pytest.approx(AURORA_5DOF_ANGLE_RMS_RAD)
    assert sensor.covariance.shape == (5, 5)


def test_noise_statistics_over_20000_readings() -> None:
    n = 20000
    rs = readings(1, n)
    pos = np.array([r.position_m for r in rs]) - P_TRUE
    tang = np.array([r.tangent for r in rs])
    np.testing.assert_allclose(np.linalg.norm(tang, axis=1), 1.0, atol=1e-12)
    sd = pos.std(axis=0)
    sigma = AURORA_5DOF_POSITION_RMS_M / math.sqrt(3.0)
    np.testing.assert_allclose(sd, sigma, rtol=0.03)  # sd of a sd estimate: 1/sqrt(2n) = 0.5 %
    np.testing.assert_allclose(pos.mean(axis=0), 0.0, atol=4 * sigma / math.sqrt(n))
    # 3-D RMS error equals the spec figure
    assert math.sqrt(np.mean(np.sum(pos**2, axis=1))) == pytest.approx(0.70e-3, rel=0.02)
    # tilt: 2-D isotropic Gaussian in the plane perpendicular to the true tangent
    t = R_TRUE[:, 2]
    e1, e2 = perpendicular_basis(t)
    c = np.stack([tang @ e1, tang @ e2], axis=1)
    sigma_a = AURORA_5DOF_ANGLE_RMS_RAD / math.sqrt(2.0)
    np.testing.assert_allclose(c.std(axis=0), sigma_a, rtol=0.03)
    assert abs(np.corrcoef(c.T)[0, 1]) < 0.03
    tilt = np.arccos(np.clip(tang @ t, -1.0, 1.0))
    assert math.sqrt(np.mean(tilt**2)) == pytest.approx(AURORA_5DOF_ANGLE_RMS_RAD, rel=0.02)


def test_roll_is_not_measured() -> None:
    # a rotation about the tip axis changes nothing in the reading
    R_rolled = R_TRUE @ rotation_from_angles(0.0, 0.0, 1.3)
    a = EMSensor(rng=np.random.default_rng(5)).measure(R_TRUE, P_TRUE)
    b = EMSensor(rng=np.random.default_rng(5)).measure(R_rolled, P_TRUE)
    np.testing.assert_allclose(a.tangent, b.tangent, atol=1e-14)
    np.testing.assert_array_equal(a.position_m, b.position_m)


def test_dropouts_keep_the_noise_sequence_and_stamps() -> None:
    clean = readings(2, 200)
    lossy = readings(2, 200, dropout_probability=0.3)
    kept = [(c, d) for c, d in zip(clean, lossy, strict=True) if d is not None]
    assert 100 < len(kept) < 180
    for c, d in kept:
        np.testing.assert_array_equal(c.position_m, d.position_m)
        assert c.stamp_s == d.stamp_s
    assert clean[4].stamp_s == pytest.approx(4 * 0.025)
    sensor = EMSensor(rng=np.random.default_rng(0))
    assert sensor.measure(R_TRUE, P_TRUE, stamp_s=12.5).stamp_s == 12.5


def test_rotation_helpers() -> None:
    rng = np.random.default_rng(4)
    for _ in range(20):
        t = rng.standard_normal(3)
        t /= np.linalg.norm(t)
        e1, e2 = perpendicular_basis(t)
        np.testing.assert_allclose(
            np.stack([e1, e2, t]) @ np.stack([e1, e2, t]).T, np.eye(3), atol=1e-14
        )
        np.testing.assert_allclose(np.cross(e1, e2), t, atol=1e-14)
        w = 0.2 * e1
        np.testing.assert_allclose(math.acos(rotate_tangent(t, w) @ t), 0.2, atol=1e-12)
    np.testing.assert_array_equal(rotate_tangent(t, np.zeros(3)), t)


@pytest.mark.parametrize(
    ('kwargs', 'match'),
    [
        ({'sigma_position_m': -1.0}, 'sigma_position_m'),
        ({'sigma_angle_rad': math.nan}, 'sigma_angle_rad'),
        ({'rate_hz': 0.0}, 'rate_hz'),
        ({'dropout_probability': 1.0}, 'dropout_probability'),
    ],
)
def test_bad_configuration(kwargs: dict, match: str) -> None:
    with pytest.raises(TrackerConfigError, match=match):
        EMSensor(rng=np.random.default_rng(0), **kwargs)


def test_bad_arguments() -> None:
    with pytest.raises(TrackerConfigError, match='Generator'):
        EMSensor(rng=42)  # type: ignore[arg-type]
    sensor = EMSensor(rng=np.random.default_rng(0))
    with pytest.raises(TrackerConfigError, match='R must have shape'):
        sensor.measure(np.eye(2), P_TRUE)
    with pytest.raises(TrackerConfigError, match='p must have shape'):
        sensor.measure(R_TRUE, np.zeros(2))
