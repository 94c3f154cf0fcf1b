"""Exact unicycle step (Rucker eq. 7-9) against numerical integration of eq. (1)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from needle_plant.errors import KinematicsError
from needle_plant.kinematics import (
    angles_from_rotation,
    fallahi_rates,
    finite_vector3,
    pose_arrays,
    rotation_from_angles,
    rucker_rates,
    step_exact,
)


def _random_pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    R = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
    return R, rng.uniform(-0.05, 0.05, 3)


def _integrate_rucker(R0, p0, u1, u2, k, dt):
    """Rucker eq. (1) with DOP853, state [p, R.ravel()]."""

    def rhs(_t, y):
        R_dot, p_dot = rucker_rates(y[3:].reshape(3, 3), u1, u2, k)
        return np.concatenate([p_dot, R_dot.ravel()])

    y0 = np.concatenate([p0, R0.ravel()])
    sol = solve_ivp(rhs, (0.0, dt), y0, method='DOP853', rtol=1e-12, atol=1e-15)
    assert sol.success
    y = sol.y[:, -1]
    return y[3:].reshape(3, 3), y[:3]


CASES = [
    # (u1 [m/s], u2 [rad/s], k [1/m], dt [s])
    (0.002, 0.7, 2.5, 0.05),
    (0.02, -3.0, 7.8, 0.4),
    (0.002, 0.0, 2.5, 10.0),  # u2 = 0: planar arc
    (0.0, 4.0, 2.5, 0.3),  # u1 = 0: pure roll
    (0.003, 0.2, 2.6, 1e-7),  # q dt < 1e-6: series branch
    (0.02, 12.0, 10.0, 3.0),  # large dt: several turns
    (-0.004, 1.5, 3.0, 0.8),  # retraction
]


@pytest.mark.parametrize(('u1', 'u2', 'k', 'dt'), CASES)
def test_step_exact_matches_ode(u1, u2, k, dt):
    rng = np.random.default_rng(7)
    R0, p0 = _random_pose(rng)
    R_ode, p_ode = _integrate_rucker(R0, p0, u1, u2, k, dt)
    R_ex, p_ex = step_exact(R0, p0, u1, u2, k, dt)
    np.testing.assert_allclose(p_ex, p_ode, rtol=0, atol=1e-9)
    np.testing.assert_allclose(R_ex, R_ode, rtol=0, atol=1e-9)


def test_random_inputs_match_ode():
    rng = np.random.default_rng(11)
    for _ in range(5):
        R0, p0 = _random_pose(rng)
        u1, u2 = rng.uniform(0, 0.02), rng.uniform(-5, 5)
        k, dt = rng.uniform(1, 10), rng.uniform(0.01, 2)
        R_ode, p_ode = _integrate_rucker(R0, p0, u1, u2, k, dt)
        R_ex, p_ex = step_exact(R0, p0, u1, u2, k, dt)
        np.testing.assert_allclose(p_ex, p_ode, rtol=0, atol=1e-9)
        np.testing.assert_allclose(R_ex, R_ode, rtol=0, atol=1e-9)


def test_orthonormal_after_many_steps():
    rng = np.random.default_rng(3)
    R, p = _random_pose(rng)
    u1 = rng.uniform(0, 0.02, 10_000)
    u2 = rng.uniform(-10, 10, 10_000)
    for i in range(10_000):
        R, p = step_exact(R, p, u1[i], u2[i], 5.0, 0.002)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(('u1', 'u2', 'k', 'dt'), CASES)
def test_two_half_steps_equal_one_step(u1, u2, k, dt):
    rng = np.random.default_rng(5)
    R0, p0 = _random_pose(rng)
    R1, p1 = step_exact(R0, p0, u1, u2, k, dt)
    Rh, ph = step_exact(R0, p0, u1, u2, k, dt / 2)
    R2, p2 = step_exact(Rh, ph, u1, u2, k, dt / 2)
    np.testing.assert_allclose(p2, p1, rtol=0, atol=1e-12)
    np.testing.assert_allclose(R2, R1, rtol=0, atol=1e-12)


def test_fallahi_angles_match_exact_step():
    """Fallahi eq. (1) integrated in angles = exact step read back as angles."""
    v, u, k, t_end = 0.002, 0.3, 2.5, 20.0
    q0 = np.array([0.001, -0.002, 0.01, 0.1, -0.2, 0.4])
    sol = solve_ivp(
        lambda _t, q: fallahi_rates(q, v, u, k),
        (0.0, t_end),
        q0,
        method='DOP853',
        rtol=1e-12,
        atol=1e-15,
    )
    assert sol.success
    qf = sol.y[:, -1]
    R0 = rotation_from_angles(*q0[3:])
    R1, p1 = step_exact(R0, q0[:3], v, u, k, t_end)
    alpha, beta, gamma = angles_from_rotation(R1)
    np.testing.assert_allclose(p1, qf[:3], rtol=0, atol=1e-9)
    np.testing.assert_allclose([alpha, beta], qf[3:5], rtol=0, atol=1e-9)
    assert np.angle(np.exp(1j * (gamma - qf[5]))) == pytest.approx(0.0, abs=1e-9)


def test_angle_round_trip():
    rng = np.random.default_rng(2)
    a = rng.uniform(-np.pi, np.pi, 200)
    b = rng.uniform(-1.5, 1.5, 200)
    g = rng.uniform(-np.pi, np.pi, 200)
    a2, b2, g2 = angles_from_rotation(rotation_from_angles(a, b, g))
    np.testing.assert_allclose(a2, a, atol=1e-12)
    np.testing.assert_allclose(b2, b, atol=1e-12)
    np.testing.assert_allclose(g2, g, atol=1e-12)


def test_bad_shapes_raise():
    with pytest.raises(KinematicsError, match=r'R must have shape \(\.\.\., 3, 3\), got \(3, 2\)'):
        step_exact(np.zeros((3, 2)), np.zeros(3), 0.001, 0.0, 2.0, 0.1)
    with pytest.raises(KinematicsError, match=r'p must have shape \(\.\.\., 3\), got \(4,\)'):
        step_exact(np.eye(3), np.zeros(4), 0.001, 0.0, 2.0, 0.1)
    with pytest.raises(KinematicsError, match='dt must be >= 0'):
        step_exact(np.eye(3), np.zeros(3), 0.001, 0.0, 2.0, -0.1)
    with pytest.raises(KinematicsError, match='R must have shape'):
        angles_from_rotation(np.eye(4))


def test_batch_equals_per_item():
    rng = np.random.default_rng(9)
    n = 50
    R0 = Rotation.random(n, random_state=4).as_matrix()
    p0 = rng.uniform(-0.05, 0.05, (n, 3))
    u1 = rng.uniform(0, 0.02, n)
    u2 = rng.uniform(-5, 5, n)
    u2[:5] = 0.0
    k = rng.uniform(1, 10, n)
    dt = rng.uniform(0, 1, n)
    R_b, p_b = step_exact(R0, p0, u1, u2, k, dt)
    assert R_b.shape == (n, 3, 3)
    assert p_b.shape == (n, 3)
    for i in range(n):
        R_i, p_i = step_exact(R0[i], p0[i], u1[i], u2[i], k[i], dt[i])
        np.testing.assert_allclose(R_b[i], R_i, rtol=0, atol=1e-15)
        np.testing.assert_allclose(p_b[i], p_i, rtol=0, atol=1e-15)


def test_quaternion_conversions_match_scipy_and_round_trip() -> None:
    from scipy.spatial.transform import Rotation

    from needle_plant.kinematics import quaternion_from_rotation, rotation_from_quaternion

    Rs = Rotation.random(2000, random_state=7).as_matrix()
    # the half-turns, where Shepperd's method must pick a diagonal pivot
    Rs = [*Rs, np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0])]
    for R in Rs:
        q = quaternion_from_rotation(R)
        assert q[3] >= 0.0
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)
        np.testing.assert_allclose(rotation_from_quaternion(*q), R, atol=2e-15)
        ref = Rotation.from_matrix(R).as_quat(canonical=True)
        if q[3] > 1e-9:  # at w = 0 the sign of (x, y, z) is a convention
            np.testing.assert_allclose(q, ref, atol=2e-15)


def test_quaternion_conversions_refuse_bad_input() -> None:
    from needle_plant.kinematics import quaternion_from_rotation, rotation_from_quaternion

    with pytest.raises(KinematicsError, match='finite and nonzero'):
        rotation_from_quaternion(0.0, 0.0, 0.0, 0.0)
    with pytest.raises(KinematicsError, match='finite and nonzero'):
        rotation_from_quaternion(float('nan'), 0.0, 0.0, 1.0)
    with pytest.raises(KinematicsError, match='shape'):
        quaternion_from_rotation(np.eye(2))


def test_pose_arrays_checks_shapes_and_finiteness_naming_the_callers_arrays() -> None:
    R0 = np.eye(3).tolist()
    R, p = pose_arrays(R0, [0, 0, 1], error=KinematicsError)
    assert R.dtype == p.dtype == np.float64 and R.tolist() == R0 and p.tolist() == [0, 0, 1]
    R, p = pose_arrays(None, None, error=KinematicsError)
    np.testing.assert_array_equal(R, np.eye(3))
    np.testing.assert_array_equal(p, np.zeros(3))
    source = np.zeros(3)
    assert pose_arrays(None, source, error=KinematicsError)[1] is not source  # a new array
    with pytest.raises(KinematicsError, match=r'R0 must have shape \(3, 3\), got \(2, 2\)'):
        pose_arrays(np.eye(2), None, error=KinematicsError, names=('R0', 'p0'))
    with pytest.raises(ValueError, match=r'p must have shape \(3,\), got \(2,\)'):
        pose_arrays(None, [0.0, 1.0], error=ValueError)
    with pytest.raises(ValueError, match='R and p must be finite'):
        pose_arrays(None, [np.nan, 0.0, 0.0], error=ValueError)
    assert np.isnan(pose_arrays(None, [np.nan, 0.0, 0.0], error=ValueError, finite=False)[1][0])


def test_finite_vector3_names_the_value() -> None:
    np.testing.assert_array_equal(finite_vector3('v', (1, 2, 3), error=ValueError), [1, 2, 3])
    with pytest.raises(ValueError, match=r'v must have shape \(3,\), got \(4,\)'):
        finite_vector3('v', np.zeros(4), error=ValueError)
    with pytest.raises(KinematicsError, match=r'v must be finite, got \[0.0, inf, 0.0\]'):
        finite_vector3('v', [0.0, np.inf, 0.0], error=KinematicsError)
