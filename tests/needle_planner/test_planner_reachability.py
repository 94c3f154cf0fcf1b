"""Torus reachability of Rucker eq. (6), the Tables I-III presets and obstacle clearance."""

from __future__ import annotations

import numpy as np
import pytest

from needle_planner.errors import PlanningError, UnreachableTargetError
from needle_planner.obstacles import SphereObstacle, clearance, closest_approach
from needle_planner.paths import StraightLine
from needle_planner.reachability import (
    RUCKER_LIVER_RADIUS_OF_CURVATURE_M,
    RUCKER_LIVER_TARGETS_M,
    RUCKER_LIVER_TARGETS_MM,
    RUCKER_LIVER_TIP_ERRORS_MM,
    RUCKER_PHANTOM_RADIUS_OF_CURVATURE_M,
    RUCKER_PHANTOM_TARGETS_M,
    RUCKER_PHANTOM_TIP_ERRORS_M,
    RUCKER_PHANTOM_TIP_ERRORS_MM,
    check_target,
    is_reachable,
    required_curvature,
    tip_frame_error,
    torus_distance,
    torus_margin,
)

K_PHANTOM = 1.0 / RUCKER_PHANTOM_RADIUS_OF_CURVATURE_M


def rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def test_tip_frame_error_eq2() -> None:
    R = rot_x(0.3)
    p = np.array([0.001, -0.002, 0.01])
    target = np.array([0.0, 0.01, 0.08])
    np.testing.assert_allclose(tip_frame_error(R, p, target), R.T @ (target - p), rtol=1e-15)
    both = tip_frame_error(R, p, np.stack([target, 2 * target]))
    np.testing.assert_allclose(both[1], R.T @ (2 * target - p), rtol=1e-15)
    with pytest.raises(PlanningError, match=r'R must have shape \(3, 3\)'):
        tip_frame_error(np.eye(2), p, target)


def test_torus_surface_inside_outside() -> None:
    k = 5.0
    r = 1.0 / k
    # torus tube: (rho - r)^2 + z^2 = r^2 in any meridian half-plane
    phi = np.linspace(0.01, 2 * np.pi - 0.01, 50)  # tube angle
    psi = np.linspace(0.0, 2 * np.pi, 50)  # azimuth about the tip z axis
    rho = r + r * np.cos(phi)
    z = r * np.sin(phi)
    surface = np.column_stack([rho * np.cos(psi), rho * np.sin(psi), z])
    np.testing.assert_allclose(torus_margin(surface, k), 0.0, atol=1e-15)
    np.testing.assert_allclose(torus_distance(surface, k), 0.0, atol=1e-15)
    inside = np.column_stack([0.5 * rho * np.cos(psi) + 0.5 * r, np.zeros(50), 0.5 * z])
    assert np.all(torus_margin(inside, k) < 0.0)
    tube_centre = np.array([r, 0.0, 0.0])
    np.testing.assert_allclose(torus_distance(tube_centre, k), -r, rtol=1e-15)
    assert torus_margin([0.0, 0.0, 0.05], k) > 0.0  # straight ahead


def test_rucker_tables_are_reachable() -> None:
    assert RUCKER_PHANTOM_TARGETS_M.shape == (9, 3)
    assert np.all(is_reachable(RUCKER_PHANTOM_TARGETS_M, K_PHANTOM))
    assert np.all(is_reachable(RUCKER_LIVER_TARGETS_M, 1.0 / RUCKER_LIVER_RADIUS_OF_CURVATURE_M))
    np.testing.assert_allclose(RUCKER_PHANTOM_TIP_ERRORS_M, RUCKER_PHANTOM_TIP_ERRORS_MM * 1e-3)
    # the papers' printed means: 0.5 mm (phantom), 0.4 mm (liver)
    np.testing.assert_allclose(RUCKER_PHANTOM_TIP_ERRORS_MM.mean(), 0.5, atol=0.05)
    np.testing.assert_allclose(RUCKER_LIVER_TIP_ERRORS_MM.mean(), 0.4, atol=0.05)
    np.testing.assert_array_equal(RUCKER_LIVER_TARGETS_MM[1], [7.5, 7.5, 100.0])
    with pytest.raises(ValueError, match='read-only'):
        RUCKER_PHANTOM_TARGETS_M[0, 0] = 1.0


def test_near_lateral_point_is_not_reachable() -> None:
    target = np.array([0.001, 0.0, 0.01])
    assert not is_reachable(target, K_PHANTOM)
    with pytest.raises(UnreachableTargetError, match=r'lies 0\.6\d\d mm inside .* torus'):
        check_target(target, K_PHANTOM)
    # the suggested curvature is exactly enough
    k_needed = required_curvature(tip_frame_error(None, None, target))
    np.testing.assert_allclose(torus_margin(target, k_needed), 0.0, atol=1e-18)
    assert is_reachable(target, k_needed * (1 + 1e-9))


def test_target_behind_the_tip() -> None:
    with pytest.raises(UnreachableTargetError, match=r'not ahead of the tip: .*e_z = -5\.000 mm'):
        check_target([0.0, 0.0, -0.005], K_PHANTOM)
    assert not is_reachable([0.0, 0.0, -0.005], K_PHANTOM)


def test_check_target_from_a_rotated_pose() -> None:
    R = rot_x(np.pi / 2)  # tip z axis along tissue -y
    p = np.array([0.0, 0.0, 0.02])
    e = check_target(p + np.array([0.0, -0.05, 0.0]), K_PHANTOM, R, p)
    np.testing.assert_allclose(e, [0.0, 0.0, 0.05], atol=1e-15)
    with pytest.raises(UnreachableTargetError, match=r'not ahead .*e_z = -50\.000 mm'):
        check_target(p + np.array([0.0, 0.05, 0.0]), K_PHANTOM, R, p)  # tissue +y is behind


def test_sphere_clearance() -> None:
    line = StraightLine(0.14)
    obstacle = SphereObstacle(np.array([0.0, 0.004, 0.08]), 0.002)
    np.testing.assert_allclose(clearance(line, obstacle), 0.002, rtol=1e-9)
    d, s = closest_approach(line, obstacle)
    np.testing.assert_allclose([d, s], [0.002, 0.08], atol=1e-9)
    hit = SphereObstacle(np.array([0.0, 0.001, 0.08]), 0.002)
    np.testing.assert_allclose(clearance(line, hit), -0.001, rtol=1e-9)
    with pytest.raises(PlanningError, match='radius_m must be > 0'):
        SphereObstacle(np.zeros(3), 0.0)
    with pytest.raises(PlanningError, match=r'shape \(3,\)'):
        SphereObstacle(np.zeros(2), 0.001)
