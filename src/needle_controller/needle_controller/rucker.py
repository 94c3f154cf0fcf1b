"""Rucker et al. (T-RO 2013): sliding-mode control of a bevel-tip needle to a point or a trajectory.

The error is the target seen from the tip frame, e = R^T (p_d - p) (eq. 2).
The needle curves toward its -y axis, so it should roll until the target lies
in the tip's (z, -y) half plane, the manifold sigma = atan2(e_x, -e_y) = 0
(eq. 4), while inserting at a constant speed (eq. 5). Variations of §VIII: a
linear boundary layer (eq. 19), a limit on the total base rotation with
hysteresis (eq. 20-21) and trajectory tracking (eq. 22).

Units: SI (m, rad, s); lambda1 in m/s, lambda2 in rad/s, k in 1/m.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_controller import _validate as check
from needle_controller.base import Controller, ControllerInput, JointCommand, JointReading
from needle_controller.errors import (
    ControllerConfigError,
    ControllerInputError,
    OrientationRequiredError,
)

__all__ = [
    'RuckerSMC',
    'error_bound',
    'rucker_sign_law_batch',
    'sigma',
    'switching_function',
    'tip_error',
]


def error_bound(lam_bar: ArrayLike) -> float | NDArray[np.float64]:
    """Dimensionless error bound beta_1 = min(k ||e||) of Rucker eq. (14), corrected.

    With lam = lambda2 / (k lambda1) and q = sqrt(1 + lam^2) (DESIGN §5,
    re-derived from the Appendix coefficients with k = 1, u1 = 1, u2 = lam):
    beta_1 = (lam + (4 pi lam^2 + 2) lam / (lam^2 - 1)) / q^3. Multiply by 1/k
    for metres. Holds for the ideal sign law (5) without noise.

    Args:
        lam_bar: lambda2 / (k lambda1), scalar or array, each > 1.

    Returns:
        beta_1, a float for scalar input.

    Raises:
        ControllerConfigError (a ValueError): some lam_bar <= 1 or not finite.
    """
    lam = np.asarray(lam_bar, dtype=float)
    bad = ~(np.isfinite(lam) & (lam > 1.0))
    if np.any(bad):
        raise ControllerConfigError(
            f'lam_bar = lambda2 / (k lambda1) must be finite and > 1, got {lam[bad].tolist()}'
        )
    lam2 = lam * lam
    q = np.sqrt(1.0 + lam2)
    beta_1 = (lam + (4.0 * math.pi * lam2 + 2.0) * lam / (lam2 - 1.0)) / q**3  # Rucker eq. (14)
    return float(beta_1) if beta_1.ndim == 0 else beta_1


def tip_error(R: ArrayLike, p: ArrayLike, p_d: ArrayLike) -> NDArray[np.float64]:
    """Position error in the tip frame, e = R^T (p_d - p), Rucker eq. (2).

    Args:
        R: tip orientation (tissue <- tip), shape (..., 3, 3).
        p: tip position [m], shape (..., 3).
        p_d: desired point [m], shape (..., 3).

    Returns:
        e [m], shape (..., 3).
    """
    R = np.asarray(R, dtype=float)
    p = np.asarray(p, dtype=float)
    p_d = np.asarray(p_d, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ControllerInputError(f'R must have shape (..., 3, 3), got {R.shape}')
    if p.shape[-1:] != (3,) or p_d.shape[-1:] != (3,):
        raise ControllerInputError(
            f'p and p_d must have shape (..., 3), got {p.shape} and {p_d.shape}'
        )
    return np.einsum('...ji,...j->...i', R, p_d - p)  # Rucker eq. (2)


def sigma(e: ArrayLike) -> float | NDArray[np.float64]:
    """Manifold variable sigma = atan2(e_x, -e_y) in [-pi, pi], Rucker eq. (4).

    At the singular tangent state e_x = e_y = 0 it returns 0 (no rotation),
    where a bare atan2(0, -0.0) would give pi.
    """
    e = np.asarray(e, dtype=float)
    if e.shape[-1:] != (3,):
        raise ControllerInputError(f'e must have shape (..., 3), got {e.shape}')
    ex, ey = e[..., 0], e[..., 1]
    s = np.arctan2(ex, -ey)  # Rucker eq. (4)
    s = np.where((ex == 0.0) & (ey == 0.0), 0.0, s)
    return float(s) if s.ndim == 0 else s


def switching_function(sig: ArrayLike, epsilon_rad: float = 0.0) -> NDArray[np.float64]:
    """sign(sigma) (Rucker eq. (5)), or sigma / epsilon inside |sigma| <= epsilon (eq. (19))."""
    s = np.asarray(sig, dtype=float)
    if epsilon_rad > 0.0:
        return np.where(np.abs(s) <= epsilon_rad, s / epsilon_rad, np.sign(s))  # Rucker eq. (19)
    return np.sign(s)  # Rucker eq. (5)


def rucker_sign_law_batch(
    e: ArrayLike, lam1: ArrayLike, lam2: ArrayLike, eps: float = 0.0
) -> NDArray[np.float64]:
    """Rotation speed u2 [rad/s] of Rucker eq. (5) (eps = 0) or (19) for many cases at once.

    Args:
        e: tip-frame errors [m], shape (n, 3) (any leading shape).
        lam1: insertion speed lambda1 [m/s] (only checked: u1 = lambda1).
        lam2: rotation speed lambda2 [rad/s], broadcast over the cases.
        eps: boundary layer thickness [rad], >= 0.

    Returns:
        u2, shape e.shape[:-1].
    """
    if np.any(~(np.asarray(lam1, dtype=float) > 0.0)):
        raise ControllerConfigError(f'lam1 must be > 0 m/s, got {np.asarray(lam1).tolist()}')
    if not eps >= 0.0:
        raise ControllerConfigError(f'eps must be >= 0 rad, got {eps}')
    return np.asarray(lam2, dtype=float) * switching_function(sigma(e), eps)


class RuckerSMC(Controller):
    """Rucker sliding-mode law: sign law, boundary layer, rotation limit, trajectory tracking.

    Target mode (the input's target, else the path's end point): u1 = lambda1,
    u2 = lambda2 sign(sigma) (eq. 5) or the boundary-layer form (eq. 19); done
    when e_z <= 0 (the error stops decreasing, §V-F, IX-B), then both speeds 0.
    Trajectory mode (a time-parametrised path, s = t_s on the same clock): eq. (22).
    With the rotation limit, theta = rotation joint minus its value at reset
    (eq. 20): past theta_max the law unwinds at full speed until |theta| < alpha
    (eq. 21).

    Needs the full tip pose: an estimate without rotation raises
    OrientationRequiredError.

    Args (keyword-only, SI):
        lambda1_mps: insertion speed [m/s].
        lambda2_radps: rotation speed [rad/s].
        epsilon_rad: boundary layer thickness [rad]; 0 = pure sign law.
        rotation_limit_enabled: apply eq. (21).
        theta_max_rad: rotation limit [rad].
        alpha_rad: release threshold of the limit, 0 < alpha < theta_max [rad].
        k_p_per_s: insertion gain of eq. (22) [1/s].
    """

    name = 'rucker_smc'
    requires = frozenset({'orientation', 'target_or_path'})

    def __init__(
        self,
        *,
        lambda1_mps: float = 5e-3,
        lambda2_radps: float = 2.0 * math.pi,
        epsilon_rad: float = 0.0,
        rotation_limit_enabled: bool = False,
        theta_max_rad: float = math.radians(270.0),
        alpha_rad: float = math.radians(45.0),
        k_p_per_s: float = 0.5,
    ) -> None:
        theta_max = check.positive('theta_max_rad', theta_max_rad)
        alpha = check.finite('alpha_rad', alpha_rad)
        if not 0.0 < alpha < theta_max:
            raise ControllerConfigError(
                f'alpha_rad must be > 0 and < theta_max_rad={theta_max}, got {alpha}'
            )
        self._params: dict[str, Any] = {
            'lambda1_mps': check.positive('lambda1_mps', lambda1_mps),
            'lambda2_radps': check.positive('lambda2_radps', lambda2_radps),
            'epsilon_rad': check.non_negative('epsilon_rad', epsilon_rad),
            'rotation_limit_enabled': check.boolean(
                'rotation_limit_enabled', rotation_limit_enabled
            ),
            'theta_max_rad': theta_max,
            'alpha_rad': alpha,
            'k_p_per_s': check.non_negative('k_p_per_s', k_p_per_s),
        }
        if self._params['epsilon_rad'] > math.pi:
            raise ControllerConfigError(
                f'epsilon_rad must be <= pi, got {self._params["epsilon_rad"]}'
            )
        self.reset(0.0, JointReading(insertion_m=0.0, rotation_rad=0.0))
        self._started = False

    def reset(self, t_s: float, joints: JointReading) -> None:
        """Take the rotation joint now as theta = 0 and clear W and the end flag."""
        self._theta0 = float(joints.rotation_rad)
        self._W = 0
        self._done = False
        self._started = True

    def _target(self, inp: ControllerInput) -> NDArray[np.float64]:
        if inp.target_m is not None:
            return check.vector3('target_m', inp.target_m)
        if inp.path is not None:
            end = check.path_end(inp.path)
            if end is not None:
                return check.vector3('path end point', inp.path.position(end))
        raise ControllerInputError(
            'rucker_smc needs a target: give ControllerInput.target_m, a time-parametrised '
            'path, or a path with s_range / depth_end_m'
        )

    def update(self, inp: ControllerInput) -> JointCommand:
        """Insertion and rotation speeds for this sample.

        Raises:
            OrientationRequiredError: the estimate has no rotation.
            ControllerInputError: non-finite pose or no target.
        """
        if not self._started:
            self.reset(inp.t_s, inp.joints)
        R_est = inp.estimate.rotation
        if R_est is None:
            raise OrientationRequiredError(
                'rucker_smc needs the tip orientation (full pose), but the estimate has '
                'rotation=None; use feedback em_tracker, ground_truth or the UKF tracker'
            )
        R = np.asarray(R_est, dtype=float)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ControllerInputError(f'estimate.rotation must be a finite (3, 3) array, got {R}')
        p = check.vector3('estimate.position_m', inp.estimate.position_m)
        prm = self._params
        lam1, lam2 = prm['lambda1_mps'], prm['lambda2_radps']
        path = inp.path
        tracking = path is not None and path.time_parametrized
        if path is not None and tracking:
            s = check.clamp_to_path(path, inp.t_s)
            p_d = check.vector3('path position', path.position(s))
            dp_d = check.vector3('path velocity', path.derivative(s, 1))
        else:
            p_d = self._target(inp)
        e = tip_error(R, p, p_d)  # Rucker eq. (2)
        sig = float(sigma(e))  # Rucker eq. (4)
        switch = float(switching_function(sig, prm['epsilon_rad']))  # Rucker eq. (5) / (19)
        if tracking:
            u1 = float(np.linalg.norm(dp_d)) + prm['k_p_per_s'] * float(e[2])  # Rucker eq. (22)
            speed2 = lam2 / lam1 * abs(u1)  # Rucker eq. (22)
            s_range = getattr(inp.path, 's_range', None)
            if s_range is not None and inp.t_s >= float(s_range[1]):
                self._done = True
        else:
            u1 = lam1  # Rucker eq. (5)
            speed2 = lam2
            if e[2] <= 0.0:  # past the closest approach: the error stops decreasing (§V-F)
                self._done = True
        theta = float(inp.joints.rotation_rad) - self._theta0  # Rucker eq. (20), from the encoder
        if prm['rotation_limit_enabled']:
            # Rucker eq. (21): hysteresis between theta_max and alpha
            if abs(theta) > prm['theta_max_rad']:
                self._W = 1
            elif abs(theta) < prm['alpha_rad']:
                self._W = 0
        u2 = -speed2 * math.copysign(1.0, theta) if self._W == 1 else speed2 * switch
        if self._done:
            u1, u2 = 0.0, 0.0
        state = {
            'sigma_rad': sig,
            'e_x_m': float(e[0]),
            'e_y_m': float(e[1]),
            'e_z_m': float(e[2]),
            'W': float(self._W),
            'theta_total_rad': theta,
            'u1': u1,
            'u2': u2,
        }
        return JointCommand(
            insertion_velocity_mps=u1, rotation_velocity_radps=u2, done=self._done, state=state
        )
