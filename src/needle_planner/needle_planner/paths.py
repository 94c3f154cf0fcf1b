"""Desired needle-tip paths in the tissue frame.

Frame: origin at the entry point, z along the nominal insertion, y in-plane
(the bending plane of Fallahi §4.1), x out-of-plane. The tip starts at the
origin with R = I. Units: metres, seconds, radians; curvature in 1/m.

A path is a space curve p_d(s) over ``s_range``; s is the insertion depth [m]
for depth-parametrised paths (``time_parametrized = False``) and time [s] for
Rucker's trajectories eq. (23) and (24) (``time_parametrized = True``).
Derivatives are analytic and taken with respect to s. ``curvature`` is the
geometric curvature |p' x p''| / |p'|^3 of the space curve, which does not
depend on the parametrisation, so it can be compared with the needle's
curvature k directly.

:func:`plan_obstacle_path` builds Fallahi's obstacle-avoidance path (§4.1) under
Rucker's planning guideline (§VIII-D: path curvature at most 75 % of the
smallest expected needle curvature); :func:`validate_path` checks any path
against that guideline.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline, PPoly
from scipy.optimize import brentq, minimize_scalar

from needle_planner.errors import InfeasiblePathError, PlanningError
from needle_planner.obstacles import SphereObstacle, closest_approach

__all__ = [
    'DepthCurve',
    'DesiredPath',
    'RuckerHelix',
    'RuckerSpiral',
    'StraightLine',
    'plan_obstacle_path',
    'validate_path',
]

# Rucker §VIII-D: plan at no more than 75 % of the smallest expected curvature.
DEFAULT_CURVATURE_FRACTION = 0.75

# s may overshoot its range by this fraction of the range (round-off in callers).
_S_TOLERANCE = 1e-9


class DesiredPath(ABC):
    """A desired tip path p_d(s) in the tissue frame.

    Attributes:
        time_parametrized: True if s is time [s], False if s is depth [m].
        s_range: (s_start, s_end), depth [m] or time [s].
    """

    time_parametrized: bool
    s_range: tuple[float, float]

    # -- to implement: vectorised over s with shape (n,), return (n, 3) --------------------
    @abstractmethod
    def _position(self, s: NDArray[np.float64]) -> NDArray[np.float64]: ...

    @abstractmethod
    def _derivative(self, s: NDArray[np.float64], order: int) -> NDArray[np.float64]: ...

    # -- public API -----------------------------------------------------------------------
    def position(self, s: ArrayLike) -> NDArray[np.float64]:
        """Point(s) p_d(s) [m]: shape (3,) for a scalar s, (n, 3) for s of shape (n,)."""
        arr, scalar = self._check_s(s)
        out = self._position(arr)
        return out[0] if scalar else out

    def derivative(self, s: ArrayLike, order: int = 1) -> NDArray[np.float64]:
        """d^order p_d / ds^order, shape (3,) or (n, 3) [m / unit(s)^order]."""
        if int(order) != order or order < 1:
            raise PlanningError(f'derivative order must be an integer >= 1, got {order}')
        arr, scalar = self._check_s(s)
        out = self._derivative(arr, int(order))
        return out[0] if scalar else out

    def tangent(self, s: ArrayLike) -> NDArray[np.float64]:
        """Unit tangent dp_d/ds / |dp_d/ds|, shape (3,) or (n, 3)."""
        d1 = self.derivative(s, 1)
        return d1 / np.linalg.norm(d1, axis=-1, keepdims=True)

    def curvature(self, s: ArrayLike) -> NDArray[np.float64] | float:
        """Geometric curvature |p' x p''| / |p'|^3 of the space curve [1/m]."""
        d1 = self.derivative(s, 1)
        d2 = self.derivative(s, 2)
        speed = np.linalg.norm(d1, axis=-1)
        kappa = np.linalg.norm(np.cross(d1, d2), axis=-1) / speed**3
        return float(kappa) if np.ndim(kappa) == 0 else kappa

    def sample(self, n: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """n equally spaced parameters over s_range and their points: (s (n,), P (n, 3))."""
        if int(n) != n or n < 2:
            raise PlanningError(f'sample needs n >= 2 points, got {n}')
        s = np.linspace(self.s_range[0], self.s_range[1], int(n))
        return s, self._position(s)

    def initial_misalignment_rad(self, R: ArrayLike | None = None) -> float:
        """Angle between the path's initial tangent and the tip z axis R[:, 2] (R = I default).

        For Rucker eq. (23) this is atan(alpha / (A w)) = 4.6 deg (§VIII-C).
        """
        R_arr = np.eye(3) if R is None else np.asarray(R, dtype=float)
        if R_arr.shape != (3, 3):
            raise PlanningError(f'R must have shape (3, 3), got {R_arr.shape}')
        cos = float(np.clip(self.tangent(self.s_range[0]) @ R_arr[:, 2], -1.0, 1.0))
        return float(np.arccos(cos))

    @property
    def start_point(self) -> NDArray[np.float64]:
        """p_d at the start of s_range, shape (3,) [m]."""
        return self.position(self.s_range[0])

    @property
    def end_point(self) -> NDArray[np.float64]:
        """p_d at the end of s_range (the final target), shape (3,) [m]."""
        return self.position(self.s_range[1])

    def _check_s(self, s: ArrayLike) -> tuple[NDArray[np.float64], bool]:
        if isinstance(s, float | int):
            # Fast path for the controllers' per-tick scalar queries.
            s0, s1 = self.s_range
            tol = _S_TOLERANCE * max(s1 - s0, 1.0)
            if s0 - tol <= s <= s1 + tol:
                return np.array([min(max(float(s), s0), s1)]), True
        arr = np.asarray(s, dtype=float)
        scalar = arr.ndim == 0
        if arr.ndim > 1:
            raise PlanningError(f's must be a scalar or shape (n,), got shape {arr.shape}')
        arr = np.atleast_1d(arr)
        s0, s1 = self.s_range
        tol = _S_TOLERANCE * max(s1 - s0, 1.0)
        if not np.all(np.isfinite(arr)) or arr.min() < s0 - tol or arr.max() > s1 + tol:
            bad = arr[~np.isfinite(arr) | (arr < s0 - tol) | (arr > s1 + tol)][0]
            unit = 's' if self.time_parametrized else 'm'
            raise PlanningError(
                f'{type(self).__name__}: s = {bad} {unit} outside s_range [{s0}, {s1}] {unit}'
            )
        return np.clip(arr, s0, s1), scalar


class StraightLine(DesiredPath):
    """The brachytherapy path of Fallahi §4.2: x = y = 0, z = s over depth [0, depth_m]."""

    time_parametrized = False

    def __init__(self, depth_m: float) -> None:
        if not np.isfinite(depth_m) or depth_m <= 0.0:
            raise PlanningError(f'StraightLine depth_m must be > 0, got {depth_m} m')
        self.depth_m = float(depth_m)
        self.s_range = (0.0, self.depth_m)

    def _position(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        out = np.zeros((s.size, 3))
        out[:, 2] = s
        return out

    def _derivative(self, s: NDArray[np.float64], order: int) -> NDArray[np.float64]:
        out = np.zeros((s.size, 3))
        if order == 1:
            out[:, 2] = 1.0
        return out


class DepthCurve(DesiredPath):
    """A depth-parametrised path p_d(z) = [x_d(z), y_d(z), z] with C2 piecewise polynomials.

    Args:
        x_m: x_d(z) as a scipy PPoly (CubicSpline is one) over the depth range [m].
        y_m: y_d(z) likewise, with the same breakpoint range.
        design: Optional numbers describing how the path was made (for reports).

    Derivatives are those of the polynomial pieces, exact up to round-off.
    """

    time_parametrized = False

    def __init__(self, x_m: PPoly, y_m: PPoly, *, design: Mapping[str, float] | None = None):
        for name, poly in (('x_m', x_m), ('y_m', y_m)):
            if not isinstance(poly, PPoly):
                raise PlanningError(f'DepthCurve.{name} must be a scipy PPoly, got {type(poly)}')
        rx = (float(x_m.x[0]), float(x_m.x[-1]))
        ry = (float(y_m.x[0]), float(y_m.x[-1]))
        if not np.allclose(rx, ry, rtol=0.0, atol=1e-12):
            raise PlanningError(f'DepthCurve: x_m spans {rx} m but y_m spans {ry} m')
        if rx[1] <= rx[0]:
            raise PlanningError(f'DepthCurve: empty depth range {rx} m')
        self.x_m = x_m
        self.y_m = y_m
        self.s_range = rx
        self.design: dict[str, float] = dict(design or {})
        # derivatives of the pieces, computed once
        self._dx = [x_m] + [x_m.derivative(n) for n in range(1, 4)]
        self._dy = [y_m] + [y_m.derivative(n) for n in range(1, 4)]

    @classmethod
    def from_points(
        cls,
        z_m: ArrayLike,
        x_m: ArrayLike,
        y_m: ArrayLike,
        *,
        initial_slope: tuple[float, float] = (0.0, 0.0),
    ) -> DepthCurve:
        """Interpolate way-points with C2 cubic splines, clamped to a slope at the entry.

        Args:
            z_m: Depths, strictly increasing, shape (n,) [m].
            x_m: x_d at the depths, shape (n,) [m].
            y_m: y_d at the depths, shape (n,) [m].
            initial_slope: (dx/dz, dy/dz) at z_m[0]; the natural condition
                (zero second derivative) is used at the end.
        """
        z = np.asarray(z_m, dtype=float)
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        if z.ndim != 1 or z.size < 3 or x.shape != z.shape or y.shape != z.shape:
            raise PlanningError(
                f'from_points needs z_m, x_m, y_m of one shape (n,) with n >= 3, got '
                f'{z.shape}, {x.shape}, {y.shape}'
            )
        if np.any(np.diff(z) <= 0.0):
            raise PlanningError('from_points: z_m must be strictly increasing')
        bx = ((1, initial_slope[0]), (2, 0.0))
        by = ((1, initial_slope[1]), (2, 0.0))
        return cls(CubicSpline(z, x, bc_type=bx), CubicSpline(z, y, bc_type=by))

    def _position(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.column_stack([self.x_m(s), self.y_m(s), s])

    def _derivative(self, s: NDArray[np.float64], order: int) -> NDArray[np.float64]:
        if order >= len(self._dx):
            dx = self.x_m.derivative(order)(s)
            dy = self.y_m.derivative(order)(s)
        else:
            dx, dy = self._dx[order](s), self._dy[order](s)
        dz = np.full_like(s, 1.0 if order == 1 else 0.0)
        return np.column_stack([dx, dy, dz])

    @property
    def breakpoints_m(self) -> NDArray[np.float64]:
        """Depths where the polynomial pieces of y_d (and x_d) join, shape (m,) [m]."""
        return np.union1d(self.x_m.x, self.y_m.x)


class RuckerSpiral(DesiredPath):
    """Rucker eq. (23): the shrinking spiral used for the trajectory-tracking simulation.

    p_d(t) = [(A - alpha t) cos(w t) - A, B t^2, (A - alpha t) sin(w t)],  t in [0, duration_s].

    Defaults are the paper's (A = 300 mm, B = 0.4 mm/s^2, alpha = 12 mm/s,
    w = 0.5 rad/s, 25 s) in SI. The radius A - alpha t shrinks to 0 at 25 s,
    so the curvature rises past any needle's (k = 10 1/m near 16.7 s).
    """

    time_parametrized = True

    def __init__(
        self,
        A_m: float = 0.3,
        B_mps2: float = 0.4e-3,
        alpha_mps: float = 12e-3,
        w_radps: float = 0.5,
        duration_s: float = 25.0,
    ) -> None:
        if duration_s <= 0.0:
            raise PlanningError(f'RuckerSpiral duration_s must be > 0, got {duration_s} s')
        self.A_m, self.B_mps2, self.alpha_mps, self.w_radps = (
            float(A_m),
            float(B_mps2),
            float(alpha_mps),
            float(w_radps),
        )
        self.s_range = (0.0, float(duration_s))

    def _position(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        A, B, a, w = self.A_m, self.B_mps2, self.alpha_mps, self.w_radps
        rho = A - a * s
        # Rucker eq. (23)
        return np.column_stack([rho * np.cos(w * s) - A, B * s**2, rho * np.sin(w * s)])

    def _derivative(self, s: NDArray[np.float64], order: int) -> NDArray[np.float64]:
        A, B, a, w = self.A_m, self.B_mps2, self.alpha_mps, self.w_radps
        # x + A + i z = rho(t) e^{iwt} with rho linear, so by Leibniz
        # d^n/dt^n = (rho (iw)^n + n rho' (iw)^(n-1)) e^{iwt}, rho' = -alpha.
        rho = A - a * s
        iw = 1j * w
        f = (rho * iw**order + order * (-a) * iw ** (order - 1)) * np.exp(iw * s)
        if order == 1:
            dy = 2.0 * B * s
        elif order == 2:
            dy = np.full_like(s, 2.0 * B)
        else:
            dy = np.zeros_like(s)
        return np.column_stack([f.real, dy, f.imag])


class RuckerHelix(DesiredPath):
    """Rucker eq. (24): the expanding helix of the trajectory-following experiments (§IX-C).

    p_d(t) = [A t sin(w t), A t (cos(w t) - 1), B t],  t in [0, duration_s].

    A = 0.3 mm/s^2, B = 3 mm/s, w = 0.05 rad/s (phantom) or 0.03 rad/s (liver),
    stopped after 22 s; see :meth:`phantom` and :meth:`liver`.
    """

    time_parametrized = True

    def __init__(
        self,
        A_mps2: float = 0.3e-3,
        B_mps: float = 3e-3,
        w_radps: float = 0.05,
        duration_s: float = 22.0,
    ) -> None:
        if duration_s <= 0.0:
            raise PlanningError(f'RuckerHelix duration_s must be > 0, got {duration_s} s')
        if B_mps <= 0.0:
            raise PlanningError(f'RuckerHelix B_mps must be > 0 (forward insertion), got {B_mps}')
        self.A_mps2, self.B_mps, self.w_radps = float(A_mps2), float(B_mps), float(w_radps)
        self.s_range = (0.0, float(duration_s))

    @classmethod
    def phantom(cls) -> RuckerHelix:
        """The phantom trajectory of Rucker §IX-C (w = 0.05 rad/s)."""
        return cls(w_radps=0.05)

    @classmethod
    def liver(cls) -> RuckerHelix:
        """The ex vivo liver trajectory of Rucker §IX-C (w = 0.03 rad/s)."""
        return cls(w_radps=0.03)

    def _position(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        A, B, w = self.A_mps2, self.B_mps, self.w_radps
        # Rucker eq. (24)
        return np.column_stack([A * s * np.sin(w * s), A * s * (np.cos(w * s) - 1.0), B * s])

    def _derivative(self, s: NDArray[np.float64], order: int) -> NDArray[np.float64]:
        A, B, w = self.A_mps2, self.B_mps, self.w_radps
        # y + A t + i x = A t e^{iwt}; d^n/dt^n = A (t (iw)^n + n (iw)^(n-1)) e^{iwt}.
        iw = 1j * w
        g = A * (s * iw**order + order * iw ** (order - 1)) * np.exp(iw * s)
        dy = g.real - (A if order == 1 else 0.0)
        dz = np.full_like(s, B if order == 1 else 0.0)
        return np.column_stack([g.imag, dy, dz])


def validate_path(
    path: DesiredPath,
    k_min_per_m: float,
    fraction: float = DEFAULT_CURVATURE_FRACTION,
    *,
    n: int = 4001,
) -> tuple[float, float]:
    """Check Rucker's planning guideline (§VIII-D): max path curvature <= fraction * k_min.

    The curvature is sampled at n points and the largest sample refined by a
    bounded search between its neighbours.

    Args:
        path: The path to check.
        k_min_per_m: Smallest expected needle curvature [1/m], > 0.
        fraction: Allowed fraction of k_min (0.75 by default).
        n: Number of samples.

    Returns:
        (max_curvature_per_m, s_at_max): the largest curvature [1/m] and its
        parameter (depth [m] or time [s]).

    Raises:
        InfeasiblePathError: The curvature exceeds the limit; the message names
            the worst point and the excess.
    """
    if not np.isfinite(k_min_per_m) or k_min_per_m <= 0.0:
        raise PlanningError(f'k_min_per_m must be > 0, got {k_min_per_m} 1/m')
    if not 0.0 < fraction <= 1.0:
        raise PlanningError(f'fraction must be in (0, 1], got {fraction}')
    s, _ = path.sample(n)
    kappa = np.asarray(path.curvature(s))
    i = int(np.argmax(kappa))
    s_max, k_max = float(s[i]), float(kappa[i])
    lo, hi = s[max(i - 1, 0)], s[min(i + 1, s.size - 1)]
    res = minimize_scalar(lambda t: -path.curvature(float(t)), bounds=(lo, hi), method='bounded')
    if res.success and -float(res.fun) > k_max:
        s_max, k_max = float(res.x), -float(res.fun)
    limit = fraction * k_min_per_m
    if k_max > limit:
        unit = 's' if path.time_parametrized else 'm'
        where = 't' if path.time_parametrized else 'depth'
        p_mm = np.round(path.position(s_max) * 1e3, 2)
        raise InfeasiblePathError(
            f'path curvature {k_max:.4g} 1/m at {where} = {s_max:.4g} {unit} '
            f'(point {p_mm.tolist()} mm) exceeds the curvature limit {limit:.4g} 1/m '
            f'({fraction:.0%} of k_min = {k_min_per_m:.4g} 1/m) by {k_max - limit:.3g} 1/m'
        )
    return k_max, s_max


def _trapezoid(knots: list[float], values: list[float]) -> PPoly:
    """Continuous piecewise-linear PPoly through (knots, values); zero-length pieces dropped."""
    z = np.asarray(knots, dtype=float)
    v = np.asarray(values, dtype=float)
    keep = np.concatenate([[True], np.diff(z) > 0.0])
    z, v = z[keep], v[keep]
    slope = np.diff(v) / np.diff(z)
    return PPoly(np.vstack([slope, v[:-1]]), z)


def plan_obstacle_path(
    obstacle_depth_m: float = 0.08,
    obstacle_radius_m: float = 0.002,
    needle_radius_m: float = 0.635e-3,
    margin_m: float = 0.5e-3,
    depth_m: float = 0.14,
    k_min_per_m: float = 2.4,
    curvature_fraction: float = DEFAULT_CURVATURE_FRACTION,
    axis: Literal['x', 'y'] = 'y',
    side: Literal[-1, 1] = 1,
    obstacle_lateral_m: float = 0.0,
    *,
    ramp_length_m: float = 0.01,
    exit_mode: Literal['straight', 'parallel'] = 'straight',
) -> DepthCurve:
    """Plan Fallahi's obstacle-avoidance path (§4.1): bend in one plane around an obstacle.

    Design. The path bends in ``axis`` only (the other lateral coordinate is 0)
    and starts at the entry with zero offset and zero slope. Its second
    derivative d^2(lateral)/dz^2 is a trapezoid: it ramps linearly from 0 to a
    peak c over ``ramp_length_m``, holds c, and ramps back to 0 at the far edge
    of the obstacle inflated by the clearance; beyond it the path is straight
    (``exit_mode='straight'``: it keeps the tangent it has there) or a mirrored
    reverse bend brings the slope back to 0 at ``depth_m``
    (``exit_mode='parallel'``: it holds its deflection, parallel to the insertion
    axis). The lateral offset is the double integral of the trapezoid, i.e. a
    C2 piecewise cubic. Bending all the way to the obstacle's far edge gives
    the largest offset per unit curvature, so c is the *smallest* peak that
    yields the required clearance (found by a grid scan and Brent's method on
    the clearance to the obstacle's circle in the bending plane, not only at the
    obstacle's depth). The geometric curvature is at most c, and c is checked
    against ``curvature_fraction * k_min_per_m`` (Rucker §VIII-D).

    Args:
        obstacle_depth_m: Depth of the obstacle centre [m].
        obstacle_radius_m: Obstacle radius [m].
        needle_radius_m: Needle outer radius [m] (18 G: 0.635 mm).
        margin_m: Extra clearance beyond the needle radius [m].
        depth_m: Final insertion depth [m].
        k_min_per_m: Smallest expected needle curvature [1/m].
        curvature_fraction: Allowed fraction of k_min for the path curvature.
        axis: Bending axis, 'y' (in-plane, Fallahi's) or 'x'.
        side: +1 bends toward +axis, -1 toward -axis.
        obstacle_lateral_m: Offset of the obstacle centre along ``axis`` [m].
        ramp_length_m: Length of the linear curvature ramps [m] (shortened to
            fit when the obstacle is shallow).
        exit_mode: 'straight' or 'parallel', see above.

    Returns:
        The path; ``path.design`` holds the peak curvature, clearance, etc.

    Raises:
        InfeasiblePathError: No peak curvature within the limit gives the
            clearance, the obstacle reaches the entry or the final depth, or the
            'parallel' exit needs more curvature than allowed; the message names
            the failed constraint, the value, the limit and the shortfall.
        PlanningError: Arguments out of range.
    """
    for name, value in (
        ('obstacle_depth_m', obstacle_depth_m),
        ('obstacle_radius_m', obstacle_radius_m),
        ('depth_m', depth_m),
        ('k_min_per_m', k_min_per_m),
        ('ramp_length_m', ramp_length_m),
    ):
        if not np.isfinite(value) or value <= 0.0:
            raise PlanningError(f'{name} must be > 0, got {value}')
    for name, value in (('needle_radius_m', needle_radius_m), ('margin_m', margin_m)):
        if not np.isfinite(value) or value < 0.0:
            raise PlanningError(f'{name} must be >= 0, got {value}')
    if not 0.0 < curvature_fraction <= 1.0:
        raise PlanningError(f'curvature_fraction must be in (0, 1], got {curvature_fraction}')
    if axis not in ('x', 'y'):
        raise PlanningError(f"axis must be 'x' or 'y', got {axis!r}")
    if side not in (-1, 1):
        raise PlanningError(f'side must be +1 or -1, got {side}')
    if exit_mode not in ('straight', 'parallel'):
        raise PlanningError(f"exit_mode must be 'straight' or 'parallel', got {exit_mode!r}")

    k_limit = curvature_fraction * k_min_per_m
    required_m = needle_radius_m + margin_m
    inflated_m = obstacle_radius_m + required_m
    z_o = float(obstacle_depth_m)
    mm = 1e3
    if z_o - inflated_m <= 0.0:
        raise InfeasiblePathError(
            f'obstacle near edge plus clearance at depth {(z_o - inflated_m) * mm:.3f} mm '
            f'must be > 0 mm (beyond the entry point): obstacle at {z_o * mm:.1f} mm with '
            f'radius {obstacle_radius_m * mm:.2f} mm and required clearance '
            f'{required_m * mm:.3f} mm; short by {(inflated_m - z_o) * mm:.3f} mm'
        )
    z_b = z_o + inflated_m  # the bend ends where the inflated obstacle ends
    if z_b >= depth_m:
        raise InfeasiblePathError(
            f'obstacle far edge plus clearance at depth {z_b * mm:.3f} mm must be < final '
            f'depth {depth_m * mm:.1f} mm; short by {(z_b - depth_m) * mm:.3f} mm'
        )
    ramp = min(ramp_length_m, z_b / 2.0)
    bend = _trapezoid([0.0, ramp, z_b - ramp, z_b, depth_m], [0.0, 1.0, 1.0, 0.0, 0.0])
    unit = bend.antiderivative(2)  # lateral offset per unit peak curvature, u(0) = u'(0) = 0

    center = np.zeros(3)
    center[0 if axis == 'x' else 1] = obstacle_lateral_m
    center[2] = z_o
    obstacle = SphereObstacle(center, obstacle_radius_m)

    # Distance from the sampled path to the obstacle circle for many peaks at once.
    z = np.linspace(0.0, depth_m, int(np.ceil(depth_m / 2e-5)) + 1)
    u = side * unit(z)
    dz2 = (z - z_o) ** 2

    def sampled_clearance(c: NDArray[np.float64]) -> NDArray[np.float64]:
        lateral = np.multiply.outer(c, u) - obstacle_lateral_m
        return np.sqrt(lateral**2 + dz2).min(axis=-1) - obstacle_radius_m

    # 1 um above the requirement, so sampling and root-finding round-off cannot
    # leave the exact clearance below it.
    target_m = required_m + 1e-6
    grid = np.linspace(0.0, k_limit, 401)
    d_grid = sampled_clearance(grid)
    ok = np.flatnonzero(d_grid >= target_m)
    if ok.size == 0:
        best = int(np.argmax(d_grid))
        raise InfeasiblePathError(
            f'obstacle clearance {d_grid[best] * mm:.3f} mm < required {required_m * mm:.3f} mm '
            f'(needle radius {needle_radius_m * mm:.3f} mm + margin {margin_m * mm:.3f} mm) '
            f'at depth {z_o * mm:.1f} mm with curvature limit {k_limit:.3g} 1/m '
            f'({curvature_fraction:.0%} of k_min = {k_min_per_m:.3g} 1/m); '
            f'short by {(required_m - d_grid[best]) * mm:.3f} mm'
        )
    j = int(ok[0])
    if j == 0:
        peak = 0.0
    else:
        peak = brentq(
            lambda c: float(sampled_clearance(np.asarray([c]))[0]) - target_m,
            grid[j - 1],
            grid[j],
            xtol=1e-12,
        )

    c_values = [0.0, side * peak, side * peak, 0.0, 0.0]
    knots = [0.0, ramp, z_b - ramp, z_b, depth_m]
    exit_peak = 0.0
    if exit_mode == 'parallel' and peak > 0.0:
        # slope at z_b = peak * (area of the unit trapezoid) = peak * (z_b - ramp)
        length = depth_m - z_b
        ramp2 = min(ramp, length / 2.0)
        exit_peak = peak * (z_b - ramp) / (length - ramp2)
        if exit_peak > k_limit:
            raise InfeasiblePathError(
                f"'parallel' exit curvature {exit_peak:.4g} 1/m exceeds the curvature limit "
                f'{k_limit:.4g} 1/m by {exit_peak - k_limit:.3g} 1/m: only '
                f'{length * mm:.1f} mm remain after the obstacle to level the path off'
            )
        knots = [0.0, ramp, z_b - ramp, z_b, z_b + ramp2, depth_m - ramp2, depth_m]
        c_values = [0.0, peak, peak, 0.0, -exit_peak, -exit_peak, 0.0]
        c_values = [side * v for v in c_values]
    lateral = _trapezoid(knots, c_values).antiderivative(2)
    zero = PPoly(np.zeros((1, lateral.x.size - 1)), lateral.x)
    x_poly, y_poly = (lateral, zero) if axis == 'x' else (zero, lateral)
    path = DepthCurve(x_poly, y_poly)
    clear_m, z_clear = closest_approach(path, obstacle)
    if clear_m < required_m:  # defensive: the scan above already guarantees it
        raise InfeasiblePathError(
            f'obstacle clearance {clear_m * mm:.4f} mm < required {required_m * mm:.4f} mm '
            f'at depth {z_clear * mm:.2f} mm; short by {(required_m - clear_m) * mm:.4f} mm'
        )
    k_max, z_k = validate_path(path, k_min_per_m, curvature_fraction)
    path.design.update(
        peak_curvature_per_m=peak,
        exit_curvature_per_m=exit_peak,
        max_curvature_per_m=k_max,
        depth_at_max_curvature_m=z_k,
        curvature_limit_per_m=k_limit,
        clearance_m=clear_m,
        required_clearance_m=required_m,
        depth_at_min_clearance_m=z_clear,
        bend_end_depth_m=z_b,
        ramp_length_m=ramp,
        final_offset_m=float(lateral(depth_m)),
    )
    return path
