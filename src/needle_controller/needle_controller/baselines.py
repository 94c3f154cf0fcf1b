"""Baselines to compare the sliding-mode laws against: open loop and duty-cycled spinning.

Both are blind to the tip estimate except for the end condition (estimated
depth if finite, else the insertion joint).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from needle_controller import _validate as check
from needle_controller.base import Controller, ControllerInput, JointCommand, JointReading
from needle_controller.errors import ControllerConfigError

__all__ = ['DutyCycledSpinning', 'OpenLoop', 'effective_curvature', 'spinning_duty']


def _depth(inp: ControllerInput) -> float:
    """Estimated tip depth [m], or the insertion joint when the estimate has no finite z."""
    z = float(np.asarray(inp.estimate.position_m, dtype=float).reshape(-1)[2])
    return z if math.isfinite(z) else float(inp.joints.insertion_m)


def effective_curvature(k_per_m: float, duty: float) -> float:
    """Curvature [1/m] of duty-cycled spinning, k (1 - duty) (Minhas et al. 2007)."""
    return float(k_per_m) * (1.0 - float(duty))


def spinning_duty(desired_curvature_per_m: float, k_nominal_per_m: float) -> float:
    """Spinning fraction for a desired curvature, 1 - k_d / k clipped to [0, 1]."""
    return min(1.0, max(0.0, 1.0 - desired_curvature_per_m / k_nominal_per_m))


class OpenLoop(Controller):
    """Constant insertion speed, no rotation: the base angle is held where it was at reset.

    Args (keyword-only, SI):
        insertion_speed_mps: insertion speed [m/s].
        target_depth_m: stop when the depth reaches it [m].
    """

    name = 'open_loop'
    requires = frozenset({'path'})

    def __init__(self, *, insertion_speed_mps: float = 0.002, target_depth_m: float = 0.14) -> None:
        self._params: dict[str, Any] = {
            'insertion_speed_mps': check.positive('insertion_speed_mps', insertion_speed_mps),
            'target_depth_m': check.positive('target_depth_m', target_depth_m),
        }
        self.reset(0.0, JointReading(insertion_m=0.0, rotation_rad=0.0))
        self._started = False

    def reset(self, t_s: float, joints: JointReading) -> None:
        """Hold the base angle the robot has now."""
        self._hold_rad = float(joints.rotation_rad)
        self._done = False
        self._started = True

    def update(self, inp: ControllerInput) -> JointCommand:
        """Insert at constant speed until the target depth."""
        if not self._started:
            self.reset(inp.t_s, inp.joints)
        if _depth(inp) >= self._params['target_depth_m']:
            self._done = True
        v = 0.0 if self._done else self._params['insertion_speed_mps']
        return JointCommand(
            insertion_velocity_mps=v,
            rotation_position_rad=self._hold_rad,
            done=self._done,
            state={'depth_m': _depth(inp)},
        )


class DutyCycledSpinning(Controller):
    """Duty-cycled spinning (Minhas et al. 2007): curvature k (1 - duty) at constant speed.

    Each period of length T starts with a spin of `revolutions_per_spin` whole
    turns at constant speed over duty * T, then inserts without rotation with
    the bevel at `bevel_angle_rad` for (1 - duty) * T. The needle is inserted
    at constant speed throughout. The base angle is commanded as a position
    set-point (a ramp while spinning), so the bevel is back at its angle
    exactly when the spin ends.

    Give either `duty` or `desired_curvature_per_m` with `k_nominal_per_m`
    (duty = 1 - k_d / k, clipped to [0, 1]); with neither, duty = 0.5.

    Args (keyword-only, SI):
        insertion_speed_mps: insertion speed [m/s].
        period_s: spinning period T [s].
        duty: spinning fraction in [0, 1].
        desired_curvature_per_m: desired path curvature k_d >= 0 [1/m].
        k_nominal_per_m: curvature without spinning, > 0 [1/m].
        revolutions_per_spin: whole turns per spin phase, >= 1.
        bevel_angle_rad: base angle during insertion phases; None = angle at reset.
        target_depth_m: stop when the depth reaches it [m].
    """

    name = 'duty_cycle_spinning'
    requires = frozenset({'path'})

    def __init__(
        self,
        *,
        insertion_speed_mps: float = 0.002,
        period_s: float = 2.0,
        duty: float | None = None,
        desired_curvature_per_m: float | None = None,
        k_nominal_per_m: float | None = None,
        revolutions_per_spin: int = 1,
        bevel_angle_rad: float | None = None,
        target_depth_m: float = 0.14,
    ) -> None:
        if duty is not None and (
            desired_curvature_per_m is not None or k_nominal_per_m is not None
        ):
            raise ControllerConfigError(
                'give either duty or desired_curvature_per_m with k_nominal_per_m, not both; '
                f'got duty={duty}, desired_curvature_per_m={desired_curvature_per_m}'
            )
        if desired_curvature_per_m is not None or k_nominal_per_m is not None:
            if desired_curvature_per_m is None or k_nominal_per_m is None:
                raise ControllerConfigError(
                    'desired_curvature_per_m and k_nominal_per_m go together, got '
                    f'desired_curvature_per_m={desired_curvature_per_m}, '
                    f'k_nominal_per_m={k_nominal_per_m}'
                )
            kd = check.non_negative('desired_curvature_per_m', desired_curvature_per_m)
            kn = check.positive('k_nominal_per_m', k_nominal_per_m)
            duty_value = spinning_duty(kd, kn)
        elif duty is not None:
            duty_value = check.finite('duty', duty)
            if not 0.0 <= duty_value <= 1.0:
                raise ControllerConfigError(f'duty must be >= 0 and <= 1, got {duty_value}')
        else:
            duty_value = 0.5
        if isinstance(revolutions_per_spin, bool) or not isinstance(revolutions_per_spin, int):
            raise ControllerConfigError(
                f'revolutions_per_spin must be an integer >= 1, got {revolutions_per_spin!r}'
            )
        if revolutions_per_spin < 1:
            raise ControllerConfigError(
                f'revolutions_per_spin must be >= 1, got {revolutions_per_spin}'
            )
        self._duty = duty_value
        self._params: dict[str, Any] = {
            'insertion_speed_mps': check.positive('insertion_speed_mps', insertion_speed_mps),
            'period_s': check.positive('period_s', period_s),
            'duty': duty,
            'desired_curvature_per_m': desired_curvature_per_m,
            'k_nominal_per_m': k_nominal_per_m,
            'revolutions_per_spin': revolutions_per_spin,
            'bevel_angle_rad': None
            if bevel_angle_rad is None
            else check.finite('bevel_angle_rad', bevel_angle_rad),
            'target_depth_m': check.positive('target_depth_m', target_depth_m),
        }
        self.reset(0.0, JointReading(insertion_m=0.0, rotation_rad=0.0))
        self._started = False

    @property
    def duty(self) -> float:
        """Spinning fraction of each period (given, or from the desired curvature)."""
        return self._duty

    @property
    def spin_speed_radps(self) -> float:
        """Base rotation speed while spinning [rad/s] (0 when duty = 0)."""
        if self.duty == 0.0:
            return 0.0
        turns = 2.0 * math.pi * self._params['revolutions_per_spin']
        return turns / (self.duty * self._params['period_s'])

    def reset(self, t_s: float, joints: JointReading) -> None:
        """Start a period at t_s with the bevel at its chosen angle."""
        self._t0 = float(t_s)
        bevel = self._params['bevel_angle_rad']
        self._bevel_rad = float(joints.rotation_rad) if bevel is None else bevel
        self._done = False
        self._started = True

    def update(self, inp: ControllerInput) -> JointCommand:
        """Base-angle set-point of the current phase and the constant insertion speed."""
        if not self._started:
            self.reset(inp.t_s, inp.joints)
        T = self._params['period_s']
        phase = max(0.0, (inp.t_s - self._t0) / T)
        n = math.floor(phase)
        frac = phase - n
        turns = 2.0 * math.pi * self._params['revolutions_per_spin']
        spinning = frac < self.duty
        if self.duty == 0.0:
            angle = self._bevel_rad
        elif spinning:  # n spins done, the current one ramping at constant speed
            angle = self._bevel_rad + turns * (n + frac / self.duty)
        else:  # n + 1 whole turns: the bevel is back at its angle
            angle = self._bevel_rad + turns * (n + 1)
        if _depth(inp) >= self._params['target_depth_m']:
            self._done = True
        v = 0.0 if self._done else self._params['insertion_speed_mps']
        return JointCommand(
            insertion_velocity_mps=v,
            rotation_position_rad=angle,
            done=self._done,
            state={
                'duty': self.duty,
                'spinning': float(spinning),
                'spin_speed_radps': self.spin_speed_radps,
                'period_index': float(n),
            },
        )
