"""The planner core: plans from parameters, sampling, and paths rebuilt from the samples."""

from __future__ import annotations

import math

import numpy as np
import pytest

from needle_controller.base import ControllerInput, JointReading, TipEstimate
from needle_controller.registry import make_controller
from needle_planner.errors import PlannerConfigError, PlanningError
from needle_planner.params import PARAMETERS, validate
from needle_planner.paths import RuckerHelix, RuckerSpiral, StraightLine, plan_obstacle_path
from needle_planner.plan import (
    NEEDLE_CLEARANCE_M,
    TimeCurve,
    build_plan,
    path_from_samples,
    sample_path,
)
from needle_planner.planner_node import obstacles_msg, path_msg
from needle_plant.sim import PlantSim
from needle_plant.ticks import stamp_to_ns

PATHS = {
    'straight': lambda: StraightLine(0.14),
    'obstacle': lambda: plan_obstacle_path(depth_m=0.14, k_min_per_m=2.4),
    'spiral': RuckerSpiral,
    'helix': RuckerHelix.phantom,
}


def _between_samples(path, n: int = 5001) -> np.ndarray:
    s0, s1 = path.s_range
    # an irrational fraction of the range: points fall between samples, not on them
    s = s0 + (s1 - s0) * ((np.arange(n) * (math.sqrt(2.0) - 1.0)) % 1.0)
    return np.sort(s)


# ---------------------------------------------------------------------- rebuilt paths


@pytest.mark.parametrize('name', sorted(PATHS))
def test_rebuilt_path_matches_the_analytic_one(name):
    path = PATHS[name]()
    points, stamps = sample_path(path)
    rebuilt = path_from_samples(points, stamps)
    assert rebuilt.time_parametrized == path.time_parametrized
    assert rebuilt.s_range == pytest.approx(path.s_range, abs=1e-12)
    s = _between_samples(path)
    np.testing.assert_allclose(rebuilt.position(s), path.position(s), rtol=0, atol=1e-7)
    d1, d1_ref = rebuilt.derivative(s, 1), path.derivative(s, 1)
    # first derivative: dimensionless (depth) or m/s (time); relative to its size
    scale = float(np.max(np.linalg.norm(d1_ref, axis=1)))
    np.testing.assert_allclose(d1, d1_ref, rtol=0, atol=1e-5 * scale)
    np.testing.assert_allclose(rebuilt.position(path.s_range[1]), path.end_point, atol=1e-12)


def test_obstacle_path_second_derivative_close_except_at_curvature_kinks():
    path = PATHS['obstacle']()
    rebuilt = path_from_samples(*sample_path(path))
    s = _between_samples(path)
    err = np.abs(rebuilt.derivative(s, 2)[:, 1] - path.derivative(s, 2)[:, 1])
    peak = path.design['peak_curvature_per_m']
    # the trapezoid's corners are kinks of y''(z): the spline rounds them over ~1 sample
    assert err.max() < 0.01 * max(peak, 1.0)
    assert np.sqrt(np.mean(err**2)) < 1e-3 * peak


def test_sampling_grids():
    points, stamps = sample_path(StraightLine(0.14))
    assert stamps is None
    assert points.shape == (561, 3)  # 0.14 m / 0.25 mm = 560 intervals
    np.testing.assert_array_equal(points[:, :2], 0.0)
    assert np.all(np.diff(points[:, 2]) > 0)
    points, stamps = sample_path(RuckerHelix(duration_s=22.005))
    t_ns = np.round(stamps * 1e9).astype(np.int64)
    assert t_ns[0] == 0 and t_ns[-1] == 22_005_000_000
    assert np.all(np.diff(t_ns)[:-1] == 10_000_000) and np.diff(t_ns)[-1] == 5_000_000
    np.testing.assert_array_equal(stamps, t_ns * 1e-9)  # what a stamp reads back as


def test_path_from_samples_refuses_bad_samples():
    with pytest.raises(PlanningError, match=r'shape \(n, 3\) with n >= 2, got \(5, 2\)'):
        path_from_samples(np.zeros((5, 2)))
    pts = np.zeros((4, 3))
    pts[:, 2] = [0.0, 0.1, 0.1, 0.2]
    with pytest.raises(PlanningError, match=r'strictly increasing z, got z\[1\] = 0.1 m'):
        path_from_samples(pts)
    with pytest.raises(PlanningError, match=r't_s must be strictly increasing'):
        TimeCurve([0.0, 1.0, 1.0, 2.0], np.zeros((4, 3)))
    bad = np.zeros((4, 3))
    bad[2, 0] = np.nan
    with pytest.raises(PlanningError, match='finite'):
        path_from_samples(bad, [0.0, 1.0, 2.0, 3.0])


def _laws_agree(law_name: str, path, times, positions, **law_kwargs) -> int:
    """Run two fresh laws, one on the analytic path, one on the rebuilt one; same inputs."""
    rebuilt = path_from_samples(*sample_path(path))
    laws = [make_controller(law_name, **law_kwargs) for _ in range(2)]
    joints = JointReading(0.0, 0.0)
    for law in laws:
        law.reset(0.0, joints)
    compared = 0
    for t, p in zip(times, positions, strict=True):
        est = TipEstimate(p, np.array([1e-4, -2e-4, 5e-3]), np.eye(3), stamp_s=t)
        a = laws[0].update(ControllerInput(t, est, joints, path))
        b = laws[1].update(ControllerInput(t, est, joints, rebuilt))
        for key in ('S_x', 'S_y', 'u_x', 'u_y', 'e_x_m', 'e_y_m', 'e_z_m', 'sigma_rad'):
            if key in a.state:
                assert b.state[key] == pytest.approx(a.state[key], rel=1e-5, abs=1e-9), (t, key)
                compared += 1
        assert b.insertion_velocity_mps == pytest.approx(
            a.insertion_velocity_mps, rel=1e-6, abs=1e-12
        )
    return compared


def test_fallahi_law_sees_the_same_obstacle_path():
    path = PATHS['obstacle']()
    times = np.arange(0, 2500) * 0.01
    z = np.linspace(0.001, 0.139, times.size)
    positions = path.position(z) + np.array([3e-4, -2e-4, 0.0])
    assert _laws_agree('fallahi_pwm_smc', path, times, positions) > 1000


def test_rucker_trajectory_law_sees_the_same_spiral():
    path = PATHS['spiral']()
    times = np.arange(1, 2400) * 0.01 + 0.003  # between the 10 ms samples
    positions = path.position(times) + np.array([1e-3, 5e-4, -2e-3])
    assert _laws_agree('rucker_smc', path, times, positions) > 1000


def test_message_round_trip_gives_the_same_rebuilt_path():
    """What the controller node rebuilds from /needle/desired_path = plan.sampled_path()."""
    for name in ('obstacle', 'helix'):
        plan = build_plan({'path': name})
        msg = path_msg(plan)
        assert msg.header.frame_id == 'tissue' and len(msg.poses) == len(plan.samples)
        pts = np.array(
            [[q.pose.position.x, q.pose.position.y, q.pose.position.z] for q in msg.poses]
        )
        np.testing.assert_array_equal(pts, plan.samples)
        stamps_ns = [stamp_to_ns(q.header.stamp.sec, q.header.stamp.nanosec) for q in msg.poses]
        if plan.stamps_s is None:
            assert set(stamps_ns) == {0}
            stamps = None
        else:
            stamps = np.array(stamps_ns) * 1e-9
            np.testing.assert_array_equal(stamps, plan.stamps_s)
        a, b = path_from_samples(pts, stamps), plan.sampled_path()
        s = _between_samples(a, 101)
        np.testing.assert_array_equal(a.position(s), b.position(s))
        np.testing.assert_array_equal(a.derivative(s, 1), b.derivative(s, 1))


# ---------------------------------------------------------------------- plans from parameters


def test_default_plan_is_the_straight_line():
    plan = build_plan({})
    assert isinstance(plan.path, StraightLine)
    assert plan.target_m is None and plan.target_at(1.0) is None
    assert plan.obstacles == ()
    assert len(obstacles_msg(plan).markers) == 0
    assert validate({}) == {name: default for name, (default, _) in PARAMETERS.items()}


def test_obstacle_plan_publishes_the_obstacle_it_avoids():
    plan = build_plan({'path': 'obstacle'})
    assert len(plan.obstacles) == 1
    o = plan.obstacles[0]
    np.testing.assert_array_equal(o.center_m, [0.0, 0.0, 0.08])
    assert o.radius_m == 0.002
    assert plan.path.design['clearance_m'] >= NEEDLE_CLEARANCE_M
    (marker,) = obstacles_msg(plan).markers
    assert marker.type == marker.SPHERE and marker.header.frame_id == 'tissue'
    assert (marker.scale.x, marker.scale.y, marker.scale.z) == (0.004, 0.004, 0.004)
    # a user obstacle in the bending plane is planned around
    moved = build_plan({'path': 'obstacle', 'obstacles': [0.0, -0.001, 0.1, 0.0015]})
    assert moved.obstacles[0].radius_m == 0.0015
    assert moved.path.design['clearance_m'] >= NEEDLE_CLEARANCE_M


def test_moving_target_uses_the_plant_tissue_motion():
    target = [0.0, 0.01, 0.085]
    plan = build_plan({'path': 'none', 'target_m': target, 'target_motion': 'table3_case1'})
    assert plan.path is None and plan.samples.shape == (0, 3) and plan.moving_target
    sim = PlantSim({'tissue': 'rucker_phantom', 'tissue_motion': 'table3_case1'})
    for t in (0.0, 5.0, 8.5, 12.0, 17.0):
        np.testing.assert_array_equal(
            plan.target_at(t), np.array(target) + sim.plant.target_displacement(t)
        )
    assert plan.target_at(17.0)[1] == pytest.approx(0.01 - 0.0091, abs=1e-12)  # Table III: 9.1 mm
    static = build_plan({'path': 'none', 'target_m': target})
    assert not static.moving_target
    np.testing.assert_array_equal(static.target_at(10.0), target)


@pytest.mark.parametrize(
    ('params', 'message'),
    [
        ({'path': 'zigzag'}, r"path must be one of 'straight', .*got 'zigzag'"),
        ({'depth_m': -0.1}, r'depth_m must be > 0.0, got -0.1'),
        ({'depth_m': math.nan}, r'depth_m must be finite, got nan'),
        ({'k_min_per_m': 0.0}, r'k_min_per_m must be > 0.0, got 0.0'),
        ({'target_m': [0.0, 0.1]}, r'target_m must be empty or \[x, y, z\], got 2 values'),
        ({'target_m': [0.0, 'a', 0.1]}, r"target_m\[1\] must be a number, got 'a'"),
        ({'target_motion': 'table3_case2'}, r"target_motion 'table3_case2' needs a target"),
        ({'obstacles': [0.0, 0.0, 0.05]}, r'obstacles must have a multiple of 4 values, got 3'),
        ({'obstacles': [0.0, 0.0, 0.05, -0.001]}, r'obstacles\[3\] .* must be > 0 m'),
        ({'helix': 'kidney'}, r"helix must be one of 'phantom', 'liver', got 'kidney'"),
        ({'colour': 'red'}, r"unknown parameter\(s\) 'colour'; valid names: depth_m, helix"),
        # infeasible: 75 % of k_min = 0.075 1/m cannot clear the obstacle
        ({'path': 'obstacle', 'k_min_per_m': 0.1}, r"path 'obstacle': obstacle clearance .*short"),
        # a straight line through an obstacle
        (
            {'obstacles': [0.0, 0.0, 0.05, 0.002]},
            r"path 'straight' passes obstacle 0 .* at -2.000 mm, less than the required",
        ),
        # unreachable: inside the torus of radius 1/k (Rucker eq. 6)
        (
            {'path': 'none', 'target_m': [0.0, 0.05, 0.01], 'target_curvature_per_m': 7.8},
            r'target_m \[0.0, 0.05, 0.01\]: .*inside the unreachable torus',
        ),
        (
            {'path': 'none', 'target_m': [0.0, 0.0, -0.01], 'target_curvature_per_m': 7.8},
            r'not ahead of the tip',
        ),
    ],
)
def test_validate_refuses_with_a_reason(params, message):
    with pytest.raises(PlannerConfigError, match=message):
        validate(params)


def test_reachable_target_passes():
    out = validate({'path': 'none', 'target_m': [0.0, 0.01, 0.085], 'target_curvature_per_m': 7.8})
    assert out['target_m'] == [0.0, 0.01, 0.085]
