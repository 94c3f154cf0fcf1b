"""Desired paths: straight line, Fallahi's obstacle path, Rucker eq. (23) and (24)."""

from __future__ import annotations

import numpy as np
import pytest

from needle_planner.errors import InfeasiblePathError, PlanningError
from needle_planner.obstacles import SphereObstacle, clearance
from needle_planner.paths import (
    DepthCurve,
    RuckerHelix,
    RuckerSpiral,
    StraightLine,
    plan_obstacle_path,
    validate_path,
)

NEEDLE_RADIUS_M = 0.635e-3
MARGIN_M = 0.5e-3
REQUIRED_M = NEEDLE_RADIUS_M + MARGIN_M


def circle_clearance(path: DepthCurve, depth_m: float, radius_m: float, n: int = 200001) -> float:
    """Brute-force distance from the sampled path to the obstacle circle in the y-z plane."""
    _, P = path.sample(n)
    return float(np.min(np.hypot(P[:, 1], P[:, 2] - depth_m)) - radius_m)


def fd_derivative(path, s: np.ndarray, order: int, h: float) -> np.ndarray:
    """Central difference of the analytic (order - 1)-th derivative (position for order 1)."""
    lower = path.position if order == 1 else (lambda t: path.derivative(t, order - 1))
    return (lower(s + h) - lower(s - h)) / (2.0 * h)


@pytest.fixture(scope='module')
def obstacle_path() -> DepthCurve:
    return plan_obstacle_path()


def test_straight_line() -> None:
    line = StraightLine(0.14)
    assert line.s_range == (0.0, 0.14)
    assert not line.time_parametrized
    np.testing.assert_array_equal(line.position(0.05), [0.0, 0.0, 0.05])
    np.testing.assert_array_equal(line.derivative(0.05), [0.0, 0.0, 1.0])
    np.testing.assert_array_equal(line.derivative(0.05, 2), [0.0, 0.0, 0.0])
    assert line.curvature(0.07) == 0.0
    s, P = line.sample(5)
    np.testing.assert_allclose(P[:, 2], s, rtol=0, atol=0)
    np.testing.assert_array_equal(line.end_point, [0.0, 0.0, 0.14])
    with pytest.raises(PlanningError, match='outside s_range'):
        line.position(0.2)
    with pytest.raises(PlanningError, match='depth_m must be > 0'):
        StraightLine(-1.0)


def test_obstacle_path_starts_at_entry_with_zero_slope(obstacle_path: DepthCurve) -> None:
    np.testing.assert_allclose(obstacle_path.position(0.0), [0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(obstacle_path.derivative(0.0), [0.0, 0.0, 1.0], atol=1e-15)
    _, P = obstacle_path.sample(1001)
    np.testing.assert_array_equal(P[:, 0], 0.0)  # bends in y only
    assert obstacle_path.s_range == (0.0, 0.14)
    assert obstacle_path.position(0.08)[1] > 0.0  # side=+1 bends toward +y


def test_obstacle_path_curvature_within_75_percent_of_k_min(obstacle_path: DepthCurve) -> None:
    s, _ = obstacle_path.sample(100001)
    kappa = obstacle_path.curvature(s)
    assert kappa.max() <= 0.75 * 2.4
    # the design keeps it well below the limit: the smallest bend that clears
    assert kappa.max() < 0.7 * 0.75 * 2.4
    np.testing.assert_allclose(kappa.max(), obstacle_path.design['max_curvature_per_m'], rtol=1e-6)


def test_obstacle_path_clears_the_circle(obstacle_path: DepthCurve) -> None:
    brute = circle_clearance(obstacle_path, 0.08, 0.002)
    assert brute >= REQUIRED_M
    sphere = SphereObstacle(np.array([0.0, 0.0, 0.08]), 0.002)
    np.testing.assert_allclose(clearance(obstacle_path, sphere), brute, atol=1e-9)
    # the closest point is before the obstacle's depth (the path is still rising)
    assert obstacle_path.design['depth_at_min_clearance_m'] < 0.08
    # and the path at the obstacle's depth alone would overstate the clearance
    at_depth = obstacle_path.position(0.08)[1] - 0.002
    assert at_depth > brute


def test_obstacle_path_is_c2_at_joints(obstacle_path: DepthCurve) -> None:
    joints = obstacle_path.breakpoints_m[1:-1]
    assert joints.size >= 3
    h = 1e-5
    for z in joints:
        for order in (1, 2):
            # one-sided limits: the pieces meet to within round-off (y''' <= 1.2e2 1/m^2)
            left = obstacle_path.derivative(z - 1e-12, order)
            right = obstacle_path.derivative(z + 1e-12, order)
            np.testing.assert_allclose(left, right, rtol=0, atol=1e-9)
        y = obstacle_path.position(np.array([z - h, z, z + h]))[:, 1]
        second_fd = (y[0] - 2.0 * y[1] + y[2]) / h**2
        # a C2 joint leaves only the O(h y''') truncation error; a jump in y'' would show
        # as half the jump (~0.5 1/m here)
        jerk = obstacle_path.design['peak_curvature_per_m'] / obstacle_path.design['ramp_length_m']
        np.testing.assert_allclose(second_fd, obstacle_path.derivative(z, 2)[1], atol=jerk * h)


def test_obstacle_path_analytic_derivatives_match_finite_differences(
    obstacle_path: DepthCurve,
) -> None:
    s = np.linspace(0.001, 0.139, 57)
    for order, atol in ((1, 1e-9), (2, 1e-6)):
        np.testing.assert_allclose(
            obstacle_path.derivative(s, order),
            fd_derivative(obstacle_path, s, order, 1e-6),
            rtol=0,
            atol=atol,
        )


def test_obstacle_path_other_side_and_axis() -> None:
    minus = plan_obstacle_path(side=-1)
    x_path = plan_obstacle_path(axis='x')
    _, P = minus.sample(501)
    assert P[:, 1].max() <= 0.0 < -P[-1, 1]
    _, Q = x_path.sample(501)
    np.testing.assert_array_equal(Q[:, 1], 0.0)
    np.testing.assert_allclose(Q[:, 0], -P[:, 1], atol=1e-15)


def test_obstacle_path_parallel_exit_levels_off() -> None:
    path = plan_obstacle_path(exit_mode='parallel')
    np.testing.assert_allclose(path.derivative(0.14)[1], 0.0, atol=1e-12)
    assert circle_clearance(path, 0.08, 0.002) >= REQUIRED_M
    validate_path(path, 2.4)


def test_offset_obstacle_needs_less_bend() -> None:
    centred = plan_obstacle_path()
    offset = plan_obstacle_path(obstacle_lateral_m=-0.001)  # obstacle 1 mm to the other side
    assert offset.design['peak_curvature_per_m'] < centred.design['peak_curvature_per_m']
    far = plan_obstacle_path(obstacle_lateral_m=-0.01)  # already clear: a straight path
    assert far.design['peak_curvature_per_m'] == 0.0


@pytest.mark.parametrize(
    ('kwargs', 'match'),
    [
        ({'obstacle_depth_m': 0.01}, r'clearance .* mm < required 1\.135 mm .*short by'),
        ({'obstacle_radius_m': 0.01}, r'clearance .* < required .*curvature limit 1\.8 1/m'),
        ({'obstacle_depth_m': 0.002}, r'near edge plus clearance .* must be > 0 mm'),
        ({'obstacle_depth_m': 0.139}, r'far edge plus clearance .* must be < final depth'),
        ({'exit_mode': 'parallel', 'depth_m': 0.1}, r"'parallel' exit curvature .* exceeds"),
    ],
)
def test_infeasible_requests_say_why(kwargs: dict, match: str) -> None:
    with pytest.raises(InfeasiblePathError, match=match):
        plan_obstacle_path(**kwargs)


def test_bad_arguments() -> None:
    with pytest.raises(PlanningError, match='curvature_fraction'):
        plan_obstacle_path(curvature_fraction=1.5)
    with pytest.raises(PlanningError, match='axis'):
        plan_obstacle_path(axis='z')  # type: ignore[arg-type]


def test_rucker_spiral_eq23_initial_misalignment() -> None:
    spiral = RuckerSpiral()
    assert spiral.time_parametrized and spiral.s_range == (0.0, 25.0)
    np.testing.assert_allclose(spiral.position(0.0), 0.0, atol=1e-15)
    tangent = spiral.tangent(0.0)
    angle_deg = np.degrees(np.arccos(tangent[2]))
    np.testing.assert_allclose(angle_deg, np.degrees(np.arctan(12.0 / 150.0)), rtol=1e-12)
    np.testing.assert_allclose(angle_deg, 4.6, atol=0.05)  # the paper's number
    np.testing.assert_allclose(spiral.initial_misalignment_rad(), np.radians(angle_deg), rtol=1e-12)
    assert StraightLine(0.1).initial_misalignment_rad() == 0.0


def test_rucker_spiral_curvature_passes_needle_curvature() -> None:
    spiral = RuckerSpiral()
    # the radius A - alpha t is 0.1 m at 16.7 s; the B t^2 climb lowers the curvature a
    # little below 1/radius, so k = 10 1/m is passed just after 17 s
    assert spiral.curvature(16.0) < 10.0 < spiral.curvature(17.5)
    np.testing.assert_allclose(spiral.curvature(200.0 / 12.0), 10.0, rtol=0.05)
    with pytest.raises(InfeasiblePathError, match=r'path curvature .* at t = .* exceeds'):
        validate_path(spiral, 10.0, 1.0)
    max_k, t_max = validate_path(RuckerSpiral(duration_s=12.0), 10.0)
    assert max_k < 7.5 and 0.0 <= t_max <= 12.0


@pytest.mark.parametrize(
    'path',
    [RuckerSpiral(), RuckerHelix.phantom(), RuckerHelix.liver()],
    ids=['spiral', 'helix_phantom', 'helix_liver'],  # stable ids: xdist workers must agree
)
def test_rucker_paths_analytic_derivatives(path) -> None:
    t = np.linspace(0.5, path.s_range[1] - 0.5, 41)
    for order in (1, 2, 3):
        analytic = path.derivative(t, order)
        fd = fd_derivative(path, t, order, 1e-4)
        scale = np.abs(analytic).max()
        np.testing.assert_allclose(analytic, fd, rtol=0, atol=1e-7 * scale)


def test_rucker_helix_eq24() -> None:
    helix = RuckerHelix.phantom()
    assert helix.s_range == (0.0, 22.0)
    np.testing.assert_allclose(helix.position(0.0), 0.0, atol=0)
    np.testing.assert_allclose(helix.derivative(0.0), [0.0, 0.0, 3e-3], atol=1e-18)
    t = 10.0
    np.testing.assert_allclose(
        helix.position(t),
        [0.3e-3 * t * np.sin(0.5), 0.3e-3 * t * (np.cos(0.5) - 1.0), 0.03],
        rtol=1e-14,
    )
    # Rucker §IX-C: the phantom trajectory peaks at 46 % of k = 1/0.128 m
    max_k, _ = validate_path(helix, 1.0 / 0.128, 1.0)
    np.testing.assert_allclose(max_k * 0.128, 0.46, atol=0.005)
    assert RuckerHelix.liver().w_radps == 0.03


def test_depth_curve_from_points() -> None:
    z = np.linspace(0.0, 0.1, 6)
    curve = DepthCurve.from_points(z, np.zeros(6), 0.5 * 1.0 * z**2)
    np.testing.assert_allclose(curve.derivative(0.0)[:2], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(curve.position(z)[:, 1], 0.5 * z**2, atol=1e-15)
    with pytest.raises(PlanningError, match='strictly increasing'):
        DepthCurve.from_points(z[::-1], np.zeros(6), np.zeros(6))
