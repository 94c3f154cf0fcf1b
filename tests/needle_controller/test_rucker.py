"""Rucker sliding-mode control: error bound, manifold, boundary layer, limits, closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from needle_controller import (
    ControllerConfigError,
    ControllerInput,
    ControllerInputError,
    JointReading,
    NeedleControllerError,
    OrientationRequiredError,
    RuckerSMC,
    TipEstimate,
)
from needle_controller.rucker import (
    error_bound,
    rucker_sign_law_batch,
    sigma,
    switching_function,
    tip_error,
)
from needle_planner.reachability import is_reachable
from needle_plant.kinematics import rotation_from_angles, step_exact

LAM1, LAM2 = 5e-3, 2 * math.pi
EPS = math.radians(10.0)
K_PHANTOM = 1.0 / 0.128  # Rucker §IX-A: radius of curvature 12.8 cm


def test_error_bound_value_of_the_paper_example() -> None:
    # lam = 40 at k = 10 1/m: 0.85 mm, the paper's "submillimeter" example (§VII)
    assert error_bound(40.0) == pytest.approx(0.0085, rel=5e-3)
    lam, q = 40.0, math.sqrt(1 + 40.0**2)
    exact = (lam + (4 * math.pi * lam**2 + 2) * lam / (lam**2 - 1)) / q**3
    assert error_bound(40.0) == pytest.approx(exact, rel=1e-14)
    assert error_bound(40.0) / 10.0 < 1e-3


def test_error_bound_is_vectorised_and_decreasing() -> None:
    lam = np.geomspace(1.001, 1e4, 500)
    beta = error_bound(lam)
    assert beta.shape == lam.shape
    assert np.all(np.diff(beta) < 0)
    assert beta[-1] < 2e-7


@pytest.mark.parametrize('bad', [1.0, 0.5, math.nan, [2.0, 0.9]])
def test_error_bound_refuses_lam_at_or_below_one(bad) -> None:
    with pytest.raises(
        ValueError, match=r'lam_bar = lambda2 / \(k lambda1\) must be finite and > 1'
    ):
        error_bound(bad)
    with pytest.raises(ControllerConfigError):
        error_bound(bad)


def test_tip_error_is_the_target_in_tip_coordinates() -> None:
    rng = np.random.default_rng(0)
    R = rotation_from_angles(*rng.uniform(-1, 1, (3, 50)))
    p, p_d = rng.normal(size=(2, 50, 3))
    e = tip_error(R, p, p_d)
    assert e.shape == (50, 3)
    np.testing.assert_allclose(e[7], R[7].T @ (p_d[7] - p[7]), atol=1e-15)
    np.testing.assert_allclose(np.einsum('nij,nj->ni', R, e) + p, p_d, atol=1e-14)


def test_sigma_is_zero_on_the_manifold_only() -> None:
    assert sigma([0.0, -0.01, 0.05]) == 0.0
    assert sigma([0.0, -0.01, -0.05]) == 0.0
    assert sigma([0.01, 0.0, 0.0]) == pytest.approx(math.pi / 2)
    assert sigma([-0.01, 0.0, 0.0]) == pytest.approx(-math.pi / 2)
    assert abs(sigma([1e-9, 0.01, 0.0])) == pytest.approx(math.pi)
    assert sigma([0.0, 0.0, 0.05]) == 0.0  # singular tangent state: no rotation
    batch = sigma(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(batch, [0.0, math.pi / 2])


def test_boundary_layer_is_linear_inside_epsilon() -> None:
    s = np.linspace(-EPS, EPS, 21)
    np.testing.assert_allclose(switching_function(s, EPS), s / EPS, atol=1e-15)
    outside = np.array([-3.0, -EPS * 1.01, EPS * 1.01, 3.0])
    np.testing.assert_array_equal(switching_function(outside, EPS), [-1, -1, 1, 1])
    np.testing.assert_array_equal(switching_function([-0.01, 0.0, 0.02]), [-1, 0, 1])


def test_sign_law_batch_matches_the_controller() -> None:
    rng = np.random.default_rng(5)
    e = rng.normal(scale=0.01, size=(1000, 3))
    u2 = rucker_sign_law_batch(e, LAM1, LAM2, EPS)
    assert u2.shape == (1000,)
    for i in range(0, 1000, 97):
        ctrl = RuckerSMC(lambda1_mps=LAM1, lambda2_radps=LAM2, epsilon_rad=EPS)
        est = TipEstimate(np.zeros(3), np.zeros(3), np.eye(3), 0.0)
        target = e[i] if e[i, 2] > 0 else e[i] * [1, 1, -1]
        cmd = ctrl.update(ControllerInput(0.0, est, JointReading(0.0, 0.0), target_m=target))
        assert cmd.rotation_velocity_radps == pytest.approx(float(u2[i]), rel=1e-12)
    np.testing.assert_array_equal(np.abs(rucker_sign_law_batch(e, LAM1, LAM2)), LAM2)


def _cmd(ctrl: RuckerSMC, theta: float, target=(0.01, 0.0, 0.05), t: float = 0.0):
    est = TipEstimate(np.zeros(3), np.zeros(3), np.eye(3), t)
    return ctrl.update(ControllerInput(t, est, JointReading(0.0, theta), target_m=np.array(target)))


def test_rotation_limit_hysteresis() -> None:
    ctrl = RuckerSMC(rotation_limit_enabled=True, epsilon_rad=EPS)
    ctrl.reset(0.0, JointReading(0.0, 1.0))  # theta counts from the joint at reset
    deg = math.radians
    # target at e_x > 0: sigma = pi/2, the normal law rotates positive
    sequence = [(0, 0), (100, 0), (260, 0), (271, 1), (200, 1), (50, 1), (44, 0), (100, 0)]
    for theta_deg, W in sequence:
        cmd = _cmd(ctrl, 1.0 + deg(theta_deg))
        assert cmd.state['W'] == W, theta_deg
        assert cmd.state['theta_total_rad'] == pytest.approx(deg(theta_deg))
        assert cmd.rotation_velocity_radps == pytest.approx(-LAM2 if W else LAM2)
    # negative winding unwinds with positive speed
    assert _cmd(ctrl, 1.0 - deg(280)).rotation_velocity_radps == pytest.approx(LAM2)


def test_rotation_limit_disabled_by_default() -> None:
    ctrl = RuckerSMC()
    assert _cmd(ctrl, math.radians(1000)).state['W'] == 0


def test_done_when_e_z_reaches_zero_and_stays_done() -> None:
    ctrl = RuckerSMC()
    first = _cmd(ctrl, 0.0, target=(0.0, -0.01, 0.02))
    assert not first.done and first.insertion_velocity_mps == LAM1
    assert first.rotation_velocity_radps == 0.0  # on the manifold
    end = _cmd(ctrl, 0.0, target=(0.0, -0.01, 0.0))
    assert end.done and end.insertion_velocity_mps == 0.0 and end.rotation_velocity_radps == 0.0
    assert _cmd(ctrl, 0.0, target=(0.0, -0.01, 0.02)).done
    ctrl.reset(1.0, JointReading(0.0, 0.0))
    assert not _cmd(ctrl, 0.0, target=(0.0, -0.01, 0.02)).done


def _simulate(target, k: float, dt: float = 0.01, t_max: float = 60.0, **params):
    """Exact pose feedback, ideal velocity-controlled joints, exact plant."""
    ctrl = RuckerSMC(lambda1_mps=LAM1, lambda2_radps=LAM2, epsilon_rad=EPS, **params)
    R, p, theta, ins = np.eye(3), np.zeros(3), 0.0, 0.0
    ctrl.reset(0.0, JointReading(ins, theta))
    target = np.asarray(target, dtype=float)
    theta_max = 0.0
    for i in range(round(t_max / dt)):
        t = i * dt
        est = TipEstimate(p.copy(), R @ np.array([0.0, 0.0, LAM1]), R.copy(), t)
        cmd = ctrl.update(ControllerInput(t, est, JointReading(ins, theta), target_m=target))
        if cmd.done:
            return p, cmd, theta_max
        u1, u2 = cmd.insertion_velocity_mps, cmd.rotation_velocity_radps
        R, p = step_exact(R, p, u1, u2, k, dt)
        theta += u2 * dt
        ins += u1 * dt
        theta_max = max(theta_max, abs(theta))
    raise AssertionError('insertion did not terminate')


def test_closed_loop_hits_the_target_within_1mm() -> None:
    target = np.array([20e-3, -20e-3, 85e-3])  # Rucker Table I scale, reachable (eq. 6)
    assert is_reachable(target, K_PHANTOM)
    p, cmd, _ = _simulate(target, K_PHANTOM)
    assert np.linalg.norm(p - target) < 1e-3
    assert cmd.state['e_z_m'] <= 0.0


def test_closed_loop_with_rotation_limit() -> None:
    target = np.array([-30e-3, 10e-3, 100e-3])
    p, _, theta_max = _simulate(target, K_PHANTOM, rotation_limit_enabled=True)
    assert np.linalg.norm(p - target) < 1e-3
    assert theta_max <= math.radians(270) + LAM2 * 0.01 + 1e-12


def test_missing_orientation_raises() -> None:
    ctrl = RuckerSMC()
    est = TipEstimate(np.zeros(3), np.zeros(3), None, 0.0)
    inp = ControllerInput(0.0, est, JointReading(0.0, 0.0), target_m=np.array([0, 0, 0.1]))
    with pytest.raises(OrientationRequiredError, match='needs the tip orientation'):
        ctrl.update(inp)
    with pytest.raises(NeedleControllerError):
        ctrl.update(inp)


def test_missing_target_raises() -> None:
    ctrl = RuckerSMC()
    est = TipEstimate(np.zeros(3), np.zeros(3), np.eye(3), 0.0)
    with pytest.raises(ControllerInputError, match='needs a target'):
        ctrl.update(ControllerInput(0.0, est, JointReading(0.0, 0.0)))


class _Helix:
    """Rucker eq. (24), phantom case: A = 0.3 mm/s^2, B = 3 mm/s, w = 0.05 rad/s."""

    time_parametrized = True
    s_range = (0.0, 22.0)
    A, B, w = 0.3e-3, 3e-3, 0.05

    def position(self, t: float) -> np.ndarray:
        assert self.s_range[0] <= t <= self.s_range[1]  # like needle_planner.paths
        A, B, w = self.A, self.B, self.w
        return np.array([A * t * math.sin(w * t), A * t * (math.cos(w * t) - 1), B * t])

    def derivative(self, t: float, order: int = 1) -> np.ndarray:
        assert order == 1 and self.s_range[0] <= t <= self.s_range[1]
        A, B, w = self.A, self.B, self.w
        s, c = math.sin(w * t), math.cos(w * t)
        return np.array([A * (s + w * t * c), A * (c - 1 - w * t * s), B])


def test_trajectory_tracking_law_and_closed_loop() -> None:
    path = _Helix()
    ctrl = RuckerSMC(lambda1_mps=LAM1, lambda2_radps=LAM2, epsilon_rad=EPS, k_p_per_s=2.0)
    R, p, theta = np.eye(3), np.zeros(3), 0.0
    dt = 0.01
    errors = []
    for i in range(round(22.0 / dt) + 5):
        t = i * dt
        est = TipEstimate(p.copy(), np.zeros(3), R.copy(), t)
        cmd = ctrl.update(ControllerInput(t, est, JointReading(float(p[2]), theta), path=path))
        e = tip_error(R, p, path.position(t))
        u1 = np.linalg.norm(path.derivative(t)) + 2.0 * e[2]  # Rucker eq. (22)
        if cmd.done:
            break
        assert cmd.insertion_velocity_mps == pytest.approx(u1, rel=1e-12)
        assert abs(cmd.rotation_velocity_radps) <= LAM2 / LAM1 * abs(u1) * (1 + 1e-12)
        errors.append(np.linalg.norm(e))
        R, p = step_exact(
            R, p, cmd.insertion_velocity_mps, cmd.rotation_velocity_radps, K_PHANTOM, dt
        )
        theta += cmd.rotation_velocity_radps * dt
    assert cmd.done  # end of the path's time range
    assert max(errors[-500:]) < 1e-3


@pytest.mark.parametrize(
    ('params', 'match'),
    [
        ({'lambda1_mps': -5e-3}, 'lambda1_mps must be > 0'),
        ({'lambda2_radps': math.nan}, 'lambda2_radps must be finite'),
        ({'epsilon_rad': -0.1}, 'epsilon_rad must be >= 0'),
        ({'epsilon_rad': 4.0}, 'epsilon_rad must be <= pi'),
        ({'alpha_rad': 5.0}, 'alpha_rad must be > 0 and < theta_max_rad'),
        ({'theta_max_rad': 0.0}, 'theta_max_rad must be > 0'),
        ({'k_p_per_s': -1.0}, 'k_p_per_s must be >= 0'),
        ({'rotation_limit_enabled': 1}, 'rotation_limit_enabled must be true or false'),
    ],
)
def test_invalid_parameters_are_refused(params: dict, match: str) -> None:
    with pytest.raises(ControllerConfigError, match=match):
        RuckerSMC(**params)
