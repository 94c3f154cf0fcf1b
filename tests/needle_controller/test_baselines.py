"""Baselines: open loop and duty-cycled spinning (Minhas et al. 2007)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from needle_controller import (
    ControllerConfigError,
    ControllerInput,
    DutyCycledSpinning,
    JointReading,
    OpenLoop,
    TipEstimate,
)
from needle_controller.baselines import effective_curvature, spinning_duty
from needle_plant.kinematics import step_exact


def _inp(t: float, z: float, theta: float = 0.0) -> ControllerInput:
    est = TipEstimate(np.array([0.0, 0.0, z]), np.zeros(3), None, t)
    return ControllerInput(t, est, JointReading(z, theta))


def test_open_loop_inserts_and_holds_the_base_angle() -> None:
    ctrl = OpenLoop(insertion_speed_mps=0.003, target_depth_m=0.1)
    ctrl.reset(0.0, JointReading(0.0, 1.25))
    cmd = ctrl.update(_inp(1.0, 0.05, theta=1.3))
    assert cmd.insertion_velocity_mps == 0.003
    assert cmd.rotation_position_rad == 1.25
    assert math.isnan(cmd.rotation_velocity_radps)
    assert not cmd.done
    end = ctrl.update(_inp(2.0, 0.1))
    assert end.done and end.insertion_velocity_mps == 0.0


def test_duty_from_curvature_is_clipped() -> None:
    assert spinning_duty(2.0, 8.0) == pytest.approx(0.75)
    assert spinning_duty(10.0, 8.0) == 0.0
    assert spinning_duty(0.0, 8.0) == 1.0
    ctrl = DutyCycledSpinning(desired_curvature_per_m=6.0, k_nominal_per_m=8.0)
    assert ctrl.duty == pytest.approx(0.25)
    assert effective_curvature(8.0, ctrl.duty) == pytest.approx(6.0)
    assert DutyCycledSpinning().duty == 0.5


def test_spinning_set_point_ramps_then_holds_the_bevel() -> None:
    ctrl = DutyCycledSpinning(duty=0.25, period_s=2.0, bevel_angle_rad=0.5)
    ctrl.reset(10.0, JointReading(0.0, 0.0))
    angles = [
        ctrl.update(_inp(10.0 + t, 0.01)).rotation_position_rad for t in (0.0, 0.25, 0.5, 1.0, 2.25)
    ]
    two_pi = 2 * math.pi
    np.testing.assert_allclose(
        angles, [0.5, 0.5 + two_pi / 2, 0.5 + two_pi, 0.5 + two_pi, 0.5 + 1.5 * two_pi]
    )
    assert ctrl.spin_speed_radps == pytest.approx(two_pi / 0.5)


def test_spinning_gives_the_effective_curvature() -> None:
    k, v, dt = 10.0, 0.002, 0.01
    ctrl = DutyCycledSpinning(insertion_speed_mps=v, duty=0.5, period_s=1.0, revolutions_per_spin=1)
    R, p, base = np.eye(3), np.zeros(3), 0.0
    ctrl.reset(0.0, JointReading(0.0, base))
    for i in range(round(40.0 / dt)):
        cmd = ctrl.update(_inp(i * dt, float(p[2]), base))
        # ideal position servo: the base follows the ramp exactly over the step
        nxt = ctrl.update(_inp((i + 1) * dt, float(p[2]), base)).rotation_position_rad
        u2 = (nxt - cmd.rotation_position_rad) / dt
        R, p = step_exact(R, p, cmd.insertion_velocity_mps, u2, k, dt)
        base = nxt
    L = 40.0 * v
    k_eff = effective_curvature(k, 0.5)
    # bends toward -y at about k_eff: y = -(1 - cos(k_eff L)) / k_eff
    assert p[1] == pytest.approx(-(1 - math.cos(k_eff * L)) / k_eff, rel=0.05)
    assert abs(p[0]) < 0.1 * abs(p[1])


@pytest.mark.parametrize(
    ('params', 'match'),
    [
        ({'duty': 1.5}, 'duty must be >= 0 and <= 1'),
        ({'duty': 0.5, 'k_nominal_per_m': 3.0}, 'give either duty'),
        ({'desired_curvature_per_m': 2.0}, 'go together'),
        (
            {'desired_curvature_per_m': -2.0, 'k_nominal_per_m': 3.0},
            'desired_curvature_per_m must be >= 0',
        ),
        ({'period_s': -1.0}, 'period_s must be > 0'),
        ({'revolutions_per_spin': 0}, 'revolutions_per_spin must be >= 1'),
        ({'insertion_speed_mps': math.nan}, 'insertion_speed_mps must be finite'),
    ],
)
def test_spinning_refuses_bad_parameters(params: dict, match: str) -> None:
    with pytest.raises(ControllerConfigError, match=match):
        DutyCycledSpinning(**params)


def test_open_loop_refuses_bad_parameters() -> None:
    with pytest.raises(ControllerConfigError, match='insertion_speed_mps must be > 0'):
        OpenLoop(insertion_speed_mps=-0.001)
    with pytest.raises(ControllerConfigError, match='target_depth_m must be > 0'):
        OpenLoop(target_depth_m=0.0)
