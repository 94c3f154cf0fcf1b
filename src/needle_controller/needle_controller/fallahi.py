"""Fallahi et al.: four-mode PWM switching with one robust sliding-mode law per axis.

The needle's lateral motion is split into an x (out-of-plane) and a y
(in-plane) subsystem. Each sees the bevel roll gamma* only through
sin(gamma*) (x) or cos(gamma*) (y), so with gamma* restricted to four quadrant
angles each subsystem is a two-mode switched system whose PWM average is
linear in a duty cycle (Fallahi eq. (4), (8)). A sliding-mode law designed for
the averaged, uncertain subsystem (Fallahi Theorems 3.1, 3.2) gives virtual
inputs u_x, u_y; eq. (10) turns them into duty cycles d_x, d_y, and Table 1
turns the pair into a sequence of at most three modes per PWM period.

Sign convention (derived from Fallahi eq. (1) with R = Rx(alpha) Ry(beta) Rz(gamma);
the tip bends toward its -y axis):

    x_ddot ~ +k v^2 sin(gamma*)   -> modes 1, 2 (sin > 0) push x up,
    y_ddot ~ -k v^2 cos(gamma*)   -> modes 1, 4 (cos > 0) push y down (b_y < 0).

So a positive x error needs more time in modes 3, 4 (u_x < 0, d_x < 1/2), and a
positive y error needs more time in modes 1, 4 (u_y > 0, d_y > 1/2): with the
default |tan gamma*| = 1 the mode that reduces e_x > 0 and e_y > 0 together is
mode 4, gamma* = -45 deg (315 deg).

Units: SI throughout (m, rad, s; k in 1/m, eta in m/s^2, omega in 1/s). The
paper's mm values are k = 0.0024..0.0027 1/mm = 2.4..2.7 1/m, v = 2 mm/s =
0.002 m/s, eta = 0.5 mm/s^2 = 5e-4 m/s^2.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_controller import _validate as check
from needle_controller.base import Controller, ControllerInput, JointCommand, JointReading
from needle_controller.errors import ControllerConfigError, ControllerInputError

__all__ = [
    'FallahiGains',
    'FallahiSMC',
    'ReachingConditionWarning',
    'SmcOutput',
    'duty_cycle',
    'mode_angles',
    'nearest_equivalent_angle',
    'period_sequence',
    'sliding_mode_inputs',
    'switching_sequence',
    'virtual_input',
]

FyBound = Literal['tight', 'paper']


class ReachingConditionWarning(UserWarning):
    """The gains ask for more than |u| <= ubar allows: Theorems 3.1 / 3.2 do not apply."""


def duty_cycle(u: ArrayLike, ubar: float) -> float | NDArray[np.float64]:
    """Duty cycle d in [0, 1] of a virtual input u, Fallahi eq. (10), saturated.

    Args:
        u: virtual input (u_x or u_y), scalar or array, dimensionless.
        ubar: mode amplitude |sin gamma*| (x) or |cos gamma*| (y), nonzero.

    Returns:
        d = (u / |ubar| + 1) / 2 clipped to [0, 1]; a float for scalar u.
    """
    ubar = abs(float(ubar))
    if not ubar > 0.0 or not math.isfinite(ubar):
        raise ControllerInputError(f'ubar must be finite and nonzero, got {ubar}')
    d = np.clip((np.asarray(u, dtype=float) / ubar + 1.0) / 2.0, 0.0, 1.0)  # Fallahi eq. (10)
    return float(d) if d.ndim == 0 else d


def virtual_input(d: ArrayLike, ubar: float) -> float | NDArray[np.float64]:
    """Virtual input u = (2 d - 1) |ubar| of a duty cycle d in [0, 1], Fallahi eq. (5) / (9)."""
    arr = np.asarray(d, dtype=float)
    if not np.all((arr >= 0.0) & (arr <= 1.0)):
        raise ControllerInputError(f'duty cycle must be in [0, 1], got {arr.tolist()}')
    u = (2.0 * arr - 1.0) * abs(float(ubar))  # Fallahi eq. (5), (9)
    return float(u) if u.ndim == 0 else u


def _duty(name: str, d: float) -> float:
    d = float(d)
    if not 0.0 <= d <= 1.0:  # also rejects NaN
        raise ControllerInputError(f'{name} must be in [0, 1], got {d}')
    return d


def switching_sequence(d_x: float, d_y: float) -> list[tuple[int, float]]:
    """Modes and their fractions of one PWM period, Fallahi Table 1.

    Modes as in Fallahi Fig. 2: 1 (sin > 0, cos > 0), 2 (sin > 0, cos < 0),
    3 (sin < 0, cos < 0), 4 (sin < 0, cos > 0). The time with sin gamma* > 0 is
    d_x and the time with cos gamma* > 0 is d_y. Zero-length entries are dropped.

    Args:
        d_x: duty cycle of the x subsystem, in [0, 1].
        d_y: duty cycle of the y subsystem, in [0, 1].

    Returns:
        [(mode, fraction), ...] in time order; fractions sum to 1.
    """
    d_x = _duty('d_x', d_x)
    d_y = _duty('d_y', d_y)
    # Fallahi Table 1 (the tie d_x == d_y may use either column: the mode-2/4 slot is empty)
    if d_x >= d_y:
        seq = [(1, d_y), (2, d_x - d_y), (3, 1.0 - d_x)]
    else:
        seq = [(1, d_x), (4, d_y - d_x), (3, 1.0 - d_y)]
    return [(mode, frac) for mode, frac in seq if frac > 0.0]


def period_sequence(
    d_x: float, d_y: float, period_index: int, palindromic: bool = True
) -> list[tuple[int, float]]:
    """Table 1's sequence for PWM period number `period_index`.

    With `palindromic`, odd periods run the sequence backwards: the averages
    are unchanged, and consecutive periods meet in the same mode (3 -> 3 or
    1 -> 1) instead of jumping 180 deg from mode 3 back to mode 1.
    """
    seq = switching_sequence(d_x, d_y)
    if palindromic and period_index % 2 == 1:
        seq.reverse()
    return seq


def mode_angles(tan_gamma_abs: float = 1.0) -> tuple[float, float, float, float]:
    """The four gamma* [rad] of modes 1..4, one per quadrant, with |tan gamma*| given.

    Returns:
        (g, pi - g, pi + g, 2 pi - g) with g = atan(|tan gamma*|) in (0, pi/2).
    """
    t = check.positive('tan_gamma_abs', tan_gamma_abs)
    g = math.atan(t)
    return (g, math.pi - g, math.pi + g, 2.0 * math.pi - g)


def nearest_equivalent_angle(angle: float, reference: float) -> float:
    """angle + 2 pi j closest to `reference` (ties go to the positive increment) [rad]."""
    delta = math.remainder(angle - reference, 2.0 * math.pi)
    if delta == -math.pi:
        delta = math.pi
    return reference + delta


@dataclass(frozen=True)
class FallahiGains:
    """Nominal model and robust gains of the two averaged subsystems (Fallahi §3).

    Attributes:
        k_hat_per_m: geometric mean curvature sqrt(k_lo k_hi) [1/m].
        b_hat_x_mps2: nominal b_x = k_hat v^2 sqrt(cos beta*) [m/s^2] (> 0).
        b_hat_y_mps2: nominal b_y = -k_hat v^2 sqrt(cos alpha*) [m/s^2] (< 0).
        lambda_x: gain margin sqrt(k_hi / (k_lo cos beta*)) (> 1).
        lambda_y: gain margin sqrt(k_hi / (k_lo cos alpha*)) (> 1).
        ubar_x: |sin gamma*|.
        ubar_y: |cos gamma*|.
        F_y_mps2: bound on |f_y - f_hat_y| with f_hat_y = 0 [m/s^2].
        eta_mps2: reaching rate eta [m/s^2].
        omega_per_s: sliding-surface pole omega [1/s].
    """

    k_hat_per_m: float
    b_hat_x_mps2: float
    b_hat_y_mps2: float
    lambda_x: float
    lambda_y: float
    ubar_x: float
    ubar_y: float
    F_y_mps2: float
    eta_mps2: float
    omega_per_s: float

    @classmethod
    def from_bounds(
        cls,
        k_lo_per_m: float,
        k_hi_per_m: float,
        insertion_speed_mps: float,
        alpha_star_rad: float,
        beta_star_rad: float,
        tan_gamma_abs: float = 1.0,
        omega_per_s: float = 0.1,
        eta_mps2: float = 5e-4,
        fy_bound: FyBound = 'tight',
    ) -> FallahiGains:
        """Gains from the curvature bounds and the orientation box |alpha| < alpha*, |beta| < beta*.

        b_x = k v^2 cos(beta) lies in [k_lo v^2 cos beta*, k_hi v^2] and |b_y| =
        k v^2 cos(alpha) in [k_lo v^2 cos alpha*, k_hi v^2] (Fallahi eq. (11), on
        magnitudes); the nominal b_hat are their geometric means, and the robust
        margin is lambda = sqrt(b_max / b_min) (DESIGN §5 correction of eq. (13),
        (15b) and Theorems 3.1, 3.2, whose scan puts cos in the numerator and
        beta* in lambda_y).

        `fy_bound` picks F_y of Theorem 3.1, which needs |f_y - f_hat_y| <= F_y
        with f_hat_y = 0:

        - 'tight' (default): F_y = k_hi v^2 sin(alpha*) sin(beta*) |sin gamma*|,
          the supremum of f_y = k v^2 sin(alpha) sin(beta) sin(gamma*) of
          eq. (7) on the box. Sufficient for the proof and ~70 times smaller.
        - 'paper': F_y = 2 k_hi v^2 as printed in eq. (15a). It exceeds the whole
          control authority |b_y| |ubar_y|, so u_y saturates for any error and the
          y loop is pure bang-bang.

        Raises:
            ControllerConfigError: a bound out of range; the message names it.
        """
        k_lo = check.positive('k_lo_per_m', k_lo_per_m)
        k_hi = check.positive('k_hi_per_m', k_hi_per_m)
        if not k_lo < k_hi:
            raise ControllerConfigError(
                f'k_lo_per_m must be > 0 and < k_hi_per_m, got k_lo_per_m={k_lo}, k_hi_per_m={k_hi}'
            )
        v = check.positive('insertion_speed_mps', insertion_speed_mps)
        a_s = check.open_interval('alpha_star_rad', alpha_star_rad, 0.0, math.pi / 2, 'pi/2')
        b_s = check.open_interval('beta_star_rad', beta_star_rad, 0.0, math.pi / 2, 'pi/2')
        tan_g = check.positive('tan_gamma_abs', tan_gamma_abs)
        omega = check.positive('omega_per_s', omega_per_s)
        eta = check.positive('eta_mps2', eta_mps2)
        g = math.atan(tan_g)
        ubar_x = math.sin(g)  # |sin gamma*|, Fallahi eq. (3)
        ubar_y = math.cos(g)  # |cos gamma*|, Fallahi eq. (7)
        k_hat = math.sqrt(k_lo * k_hi)  # Fallahi §3.1, geometric mean of the bounds (11)
        b_hat_x = k_hat * v * v * math.sqrt(math.cos(b_s))  # Fallahi §3.1, eq. (12)
        b_hat_y = -k_hat * v * v * math.sqrt(math.cos(a_s))  # Fallahi §3.1, eq. (14)
        lambda_x = math.sqrt(k_hi / (k_lo * math.cos(b_s)))  # Fallahi Thm 3.2, DESIGN §5
        lambda_y = math.sqrt(k_hi / (k_lo * math.cos(a_s)))  # Fallahi Thm 3.1, DESIGN §5
        if fy_bound == 'tight':
            # sup of f_y of Fallahi eq. (7) over |alpha| < alpha*, |beta| < beta*, k <= k_hi
            F_y = k_hi * v * v * math.sin(a_s) * math.sin(b_s) * ubar_x
        elif fy_bound == 'paper':
            F_y = 2.0 * k_hi * v * v  # Fallahi eq. (15a), Thm 3.1
        else:
            raise ControllerConfigError(f"fy_bound must be 'tight' or 'paper', got {fy_bound!r}")
        return cls(
            k_hat_per_m=k_hat,
            b_hat_x_mps2=b_hat_x,
            b_hat_y_mps2=b_hat_y,
            lambda_x=lambda_x,
            lambda_y=lambda_y,
            ubar_x=ubar_x,
            ubar_y=ubar_y,
            F_y_mps2=F_y,
            eta_mps2=eta,
            omega_per_s=omega,
        )

    def reaching_eta_max(self) -> tuple[float, float]:
        """Largest eta [m/s^2] for which the reaching condition can hold within |u| <= ubar,
        per axis (x, y), at the most favourable point u_hat = 0.

        Theorems 3.2 / 3.1 give S S_dot <= -eta |S| for the law u = u_hat - K sgn(S) / b_hat
        (eq. (28), (19)); the saturated input |u| <= ubar can deliver it only while
        |u_hat| + K / |b_hat| <= ubar. With u_hat = 0: K_x = lambda_x eta <= b_hat_x ubar_x
        (eq. (29)) and K_y = lambda_y (F_y + eta) <= |b_hat_y| ubar_y (eq. (20)).
        """
        eta_x = self.b_hat_x_mps2 * self.ubar_x / self.lambda_x
        eta_y = abs(self.b_hat_y_mps2) * self.ubar_y / self.lambda_y - self.F_y_mps2
        return eta_x, eta_y

    def reaching_condition(self) -> str | None:
        """None if the reaching condition can hold with |u| <= ubar, else why not (a message
        with eta and the limit per axis)."""
        eta_x, eta_y = self.reaching_eta_max()
        bad = []
        if self.eta_mps2 > eta_x:
            bad.append(f'x: eta <= b_hat_x ubar_x / lambda_x = {eta_x:.3g} m/s^2')
        if self.eta_mps2 > eta_y:
            bad.append(f'y: eta <= |b_hat_y| ubar_y / lambda_y - F_y = {eta_y:.3g} m/s^2')
        if not bad:
            return None
        return (
            f'eta = {self.eta_mps2:.3g} m/s^2 exceeds the control authority ({"; ".join(bad)}): '
            'the reaching condition of Fallahi Thm 3.1 / 3.2 cannot hold with |u| <= ubar, so '
            'the virtual inputs saturate at every tick and the PWM law runs as a bang-bang '
            'quadrant selector (duty cycles 0 or 1), not in the averaged regime'
        )

    def robust_gain_x(self, u_hat_x: ArrayLike) -> NDArray[np.float64]:
        """Robust gain K_x [m/s^2] for the equivalent control u_hat_x, Fallahi eq. (29)."""
        u = np.asarray(u_hat_x, dtype=float)
        return self.lambda_x * self.eta_mps2 + (self.lambda_x - 1.0) * np.abs(self.b_hat_x_mps2 * u)

    def robust_gain_y(self, u_hat_y: ArrayLike) -> NDArray[np.float64]:
        """Robust gain K_y [m/s^2] for the equivalent control u_hat_y, Fallahi eq. (20)."""
        u = np.asarray(u_hat_y, dtype=float)
        return self.lambda_y * (self.F_y_mps2 + self.eta_mps2) + (self.lambda_y - 1.0) * np.abs(
            self.b_hat_y_mps2 * u
        )


class SmcOutput(NamedTuple):
    """One evaluation of both sliding-mode laws (scalars or arrays of one shape)."""

    S_x: NDArray[np.float64]
    S_y: NDArray[np.float64]
    u_hat_x: NDArray[np.float64]
    u_hat_y: NDArray[np.float64]
    K_x: NDArray[np.float64]
    K_y: NDArray[np.float64]
    u_x: NDArray[np.float64]
    u_y: NDArray[np.float64]
    d_x: NDArray[np.float64]
    d_y: NDArray[np.float64]


def _switch(S: NDArray[np.float64], phi: float) -> NDArray[np.float64]:
    """sgn(S), or sat(S / phi) inside a boundary layer of width phi [m/s] when phi > 0."""
    if phi > 0.0:
        return np.clip(S / phi, -1.0, 1.0)
    return np.sign(S)


def sliding_mode_inputs(
    gains: FallahiGains,
    e_x: ArrayLike,
    de_x: ArrayLike,
    ddx_d: ArrayLike,
    e_y: ArrayLike,
    de_y: ArrayLike,
    ddy_d: ArrayLike,
    boundary_layer_mps: float = 0.0,
) -> SmcOutput:
    """Both laws of Fallahi §3.2 on the averaged subsystems, with saturation and eq. (10).

    Args:
        gains: nominal model and robust gains.
        e_x, e_y: deflection errors x - x_d, y - y_d [m].
        de_x, de_y: their rates [m/s].
        ddx_d, ddy_d: desired lateral accelerations [m/s^2].
        boundary_layer_mps: 0 for sgn(S); phi > 0 [m/s] for sat(S / phi).

    Returns:
        Sliding surfaces [m/s], equivalent controls, robust gains [m/s^2],
        saturated virtual inputs |u_i| <= ubar_i and duty cycles.
    """
    g = gains
    e_x, de_x, ddx_d = (np.asarray(a, dtype=float) for a in (e_x, de_x, ddx_d))
    e_y, de_y, ddy_d = (np.asarray(a, dtype=float) for a in (e_y, de_y, ddy_d))
    w = g.omega_per_s
    S_x = de_x + w * e_x  # Fallahi eq. (26)
    S_y = de_y + w * e_y  # Fallahi eq. (16)
    u_hat_x = (ddx_d - w * de_x) / g.b_hat_x_mps2  # Fallahi eq. (27)
    f_hat_y = 0.0  # nominal f_y: alpha, beta are not measured (Fallahi §3.1)
    u_hat_y = (-f_hat_y + ddy_d - w * de_y) / g.b_hat_y_mps2  # Fallahi eq. (18)
    K_x = g.robust_gain_x(u_hat_x)  # Fallahi eq. (29)
    K_y = g.robust_gain_y(u_hat_y)  # Fallahi eq. (20)
    u_x = u_hat_x - K_x * _switch(S_x, boundary_layer_mps) / g.b_hat_x_mps2  # Fallahi eq. (28)
    u_y = u_hat_y - K_y * _switch(S_y, boundary_layer_mps) / g.b_hat_y_mps2  # Fallahi eq. (19)
    # the averaged input cannot exceed one mode held for the whole period (Fallahi eq. (5), (9))
    u_x = np.clip(u_x, -g.ubar_x, g.ubar_x)
    u_y = np.clip(u_y, -g.ubar_y, g.ubar_y)
    d_x = np.asarray(duty_cycle(u_x, g.ubar_x))  # Fallahi eq. (10)
    d_y = np.asarray(duty_cycle(u_y, g.ubar_y))  # Fallahi eq. (10)
    return SmcOutput(S_x, S_y, u_hat_x, u_hat_y, K_x, K_y, u_x, u_y, d_x, d_y)


class FallahiSMC(Controller):
    """Fallahi four-mode PWM sliding-mode control of the tip deflection (x, y).

    Per update: errors e = p - p_d(z) at the estimated depth z, desired rates
    chain-ruled from depth (x_d_dot = x_d'(z) z_dot, x_d_ddot = x_d''(z) z_dot^2),
    both sliding-mode laws, duty cycles. The duty cycles are latched at the
    start of each PWM period; within the period the commanded base angle
    follows Table 1's sequence in time (palindromic: odd periods backwards),
    moving between mode angles the short way. The insertion speed is constant.

    Args (keyword-only, SI):
        k_lo_per_m, k_hi_per_m: curvature bounds, 0 < k_lo < k_hi [1/m].
        insertion_speed_mps: constant insertion speed v [m/s].
        alpha_star_rad, beta_star_rad: orientation box, in (0, pi/2) [rad].
        tan_gamma_abs: |tan gamma*| of the mode angles (> 1 favours x).
        omega_per_s: sliding-surface pole [1/s].
        eta_mps2: reaching rate [m/s^2].
        pwm_period_s: PWM period [s].
        boundary_layer_mps: 0 = sgn(S); phi > 0 = sat(S / phi) [m/s].
        fy_bound: 'tight' or 'paper', see :meth:`FallahiGains.from_bounds`.
        roll_offset_rad: tip roll minus base angle [rad] (constant, no torsion).
        target_depth_m: end depth when the path gives none [m].
        palindromic: reverse the sequence in odd periods (fewer rotations).
    """

    name = 'fallahi_pwm_smc'
    requires = frozenset({'path'})
    dimensionless = ('tan_gamma_abs',)  # |tan gamma*|, a ratio

    def __init__(
        self,
        *,
        k_lo_per_m: float = 2.4,
        k_hi_per_m: float = 2.7,
        insertion_speed_mps: float = 0.002,
        alpha_star_rad: float = 0.2,
        beta_star_rad: float = 0.2,
        tan_gamma_abs: float = 1.0,
        omega_per_s: float = 0.1,
        eta_mps2: float = 5e-4,
        pwm_period_s: float = 1.0,
        boundary_layer_mps: float = 0.0,
        fy_bound: FyBound = 'tight',
        roll_offset_rad: float = 0.0,
        target_depth_m: float = 0.14,
        palindromic: bool = True,
    ) -> None:
        self.gains = FallahiGains.from_bounds(
            k_lo_per_m,
            k_hi_per_m,
            insertion_speed_mps,
            alpha_star_rad,
            beta_star_rad,
            tan_gamma_abs,
            omega_per_s,
            eta_mps2,
            fy_bound,
        )
        self._params: dict[str, Any] = {
            'k_lo_per_m': float(k_lo_per_m),
            'k_hi_per_m': float(k_hi_per_m),
            'insertion_speed_mps': float(insertion_speed_mps),
            'alpha_star_rad': float(alpha_star_rad),
            'beta_star_rad': float(beta_star_rad),
            'tan_gamma_abs': float(tan_gamma_abs),
            'omega_per_s': float(omega_per_s),
            'eta_mps2': float(eta_mps2),
            'pwm_period_s': check.positive('pwm_period_s', pwm_period_s),
            'boundary_layer_mps': check.non_negative('boundary_layer_mps', boundary_layer_mps),
            'fy_bound': fy_bound,
            'roll_offset_rad': check.finite('roll_offset_rad', roll_offset_rad),
            'target_depth_m': check.positive('target_depth_m', target_depth_m),
            'palindromic': check.boolean('palindromic', palindromic),
        }
        self._angles = mode_angles(tan_gamma_abs)
        #: why the reaching condition cannot hold with these gains (None: it can)
        self.reaching_warning = self.gains.reaching_condition()
        if self.reaching_warning is not None:
            # the default warnings filter shows it once per call site and process
            warnings.warn(self.reaching_warning, ReachingConditionWarning, stacklevel=2)
        self._started = False
        self.reset(0.0, JointReading(insertion_m=0.0, rotation_rad=0.0))
        self._started = False

    def reset(self, t_s: float, joints: JointReading) -> None:
        """Start a new PWM period at t_s, commanding the base angle the robot has now."""
        self._t0 = float(t_s)
        self._period_index = -1
        self._sequence: list[tuple[int, float]] = []
        self._d_latched = (0.5, 0.5)
        self._mode = 0
        # unwrapped tip roll commanded so far; starts where the robot is (bumpless)
        self._gamma_cmd = float(joints.rotation_rad) + self._params['roll_offset_rad']
        self._total_rotation = 0.0
        self._done = False
        self._started = True

    def _desired(self, inp: ControllerInput, z: float, z_dot: float) -> tuple[NDArray, ...]:
        """Desired lateral position [m], velocity [m/s] and acceleration [m/s^2] (x, y)."""
        path = inp.path
        if path is None:  # straight line along the insertion axis
            zero = np.zeros(2)
            return zero, zero, zero
        if path.time_parametrized:
            s = check.clamp_to_path(path, inp.t_s)
            p_d = np.asarray(path.position(s), dtype=float)[:2]
            dp_d = np.asarray(path.derivative(s, 1), dtype=float)[:2]
            ddp_d = np.asarray(path.derivative(s, 2), dtype=float)[:2]
            return p_d, dp_d, ddp_d
        s = check.clamp_to_path(path, z)
        p_d = np.asarray(path.position(s), dtype=float)[:2]
        dp_dz = np.asarray(path.derivative(s, 1), dtype=float)[:2]
        ddp_dz = np.asarray(path.derivative(s, 2), dtype=float)[:2]
        # chain rule from depth, neglecting z_ddot (constant insertion speed)
        return p_d, dp_dz * z_dot, ddp_dz * z_dot * z_dot

    def _end_reached(self, inp: ControllerInput, z: float) -> bool:
        path = inp.path
        if path is not None and path.time_parametrized:
            s_range = getattr(path, 's_range', None)
            if s_range is not None and inp.t_s >= float(s_range[1]):
                return True
            end = getattr(path, 'depth_end_m', None)
        else:
            end = check.path_end(path) if path is not None else None
        if end is None:
            end = self._params['target_depth_m']
        return z >= float(end)

    def update(self, inp: ControllerInput) -> JointCommand:
        """Sliding-mode inputs, duty cycles, and the base angle of the current mode.

        Raises:
            ControllerInputError: the position or lateral velocity is not finite.
        """
        if not self._started:
            self.reset(inp.t_s, inp.joints)
        p = check.vector3('estimate.position_m', inp.estimate.position_m)
        vel = np.asarray(inp.estimate.velocity_mps, dtype=float)
        if vel.shape != (3,) or not np.all(np.isfinite(vel[:2])):
            raise ControllerInputError(
                f'estimate.velocity_mps must have shape (3,) with finite x, y, got {vel.tolist()}'
            )
        v = self._params['insertion_speed_mps']
        z = float(p[2])
        z_dot = float(vel[2]) if math.isfinite(vel[2]) else v
        p_d, dp_d, ddp_d = self._desired(inp, z, z_dot)
        e = p[:2] - p_d
        de = vel[:2] - dp_d
        out = sliding_mode_inputs(
            self.gains,
            e[0],
            de[0],
            ddp_d[0],
            e[1],
            de[1],
            ddp_d[1],
            self._params['boundary_layer_mps'],
        )
        self._schedule(inp.t_s, float(out.d_x), float(out.d_y))
        if self._end_reached(inp, z):
            self._done = True
        state = {
            'S_x': float(out.S_x),
            'S_y': float(out.S_y),
            'u_x': float(out.u_x),
            'u_y': float(out.u_y),
            'd_x': self._d_latched[0],
            'd_y': self._d_latched[1],
            'mode': float(self._mode),
            'gamma_star_rad': self._gamma_cmd,
            'total_rotation_rad': self._total_rotation,
            'e_x_m': float(e[0]),
            'e_y_m': float(e[1]),
            'period_index': float(self._period_index),
        }
        return JointCommand(
            insertion_velocity_mps=0.0 if self._done else v,
            rotation_position_rad=self._gamma_cmd - self._params['roll_offset_rad'],
            done=self._done,
            state=state,
        )

    def _schedule(self, t_s: float, d_x: float, d_y: float) -> None:
        """Latch duties at a period start; move the commanded roll to the current mode."""
        T = self._params['pwm_period_s']
        # the tiny offset keeps t = t0 + n T summed from float steps inside period n
        phase = (t_s - self._t0) / T + 1e-9
        n = math.floor(phase)
        if n != self._period_index:
            self._period_index = n
            self._d_latched = (d_x, d_y)
            self._sequence = period_sequence(d_x, d_y, n, self._params['palindromic'])
        frac = phase - n
        mode = self._sequence[-1][0]
        cum = 0.0
        for m, f in self._sequence:
            cum += f
            if frac < cum:
                mode = m
                break
        self._mode = mode
        target = nearest_equivalent_angle(self._angles[mode - 1], self._gamma_cmd)
        self._total_rotation += abs(target - self._gamma_cmd)
        self._gamma_cmd = target
