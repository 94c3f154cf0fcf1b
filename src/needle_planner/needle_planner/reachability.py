"""Which target points a bevel-tip needle can reach: the torus test of Rucker eq. (6).

A needle of curvature k inserted from the tip pose (R, p) cannot reach targets
inside the horn torus of tube radius r = 1/k centred at the tip and aligned
with the tip z axis. With the target error in the tip frame (Rucker eq. 2)

    e = R^T (target - p),

the target is reachable iff (Rucker eq. 6)

    (sqrt(e_x^2 + e_y^2) - 1/k)^2 + e_z^2 - 1/k^2 >= 0.

Because duty-cycled spinning gives any curvature in [0, k], the torus of the
needle's natural (largest) curvature k is the unreachable set. When k is
uncertain, pass the smallest expected value for a conservative check.

Also here: the targets and tip errors of Rucker Tables I-III, as printed (mm)
and in SI.

Units: metres, 1/m; the torus margin is in m^2.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_planner.errors import PlanningError, UnreachableTargetError
from needle_plant.kinematics import pose_arrays

__all__ = [
    'RUCKER_LIVER_RADIUS_OF_CURVATURE_M',
    'RUCKER_LIVER_TARGETS_M',
    'RUCKER_LIVER_TARGETS_MM',
    'RUCKER_LIVER_TIP_ERRORS_M',
    'RUCKER_LIVER_TIP_ERRORS_MM',
    'RUCKER_PHANTOM_RADIUS_OF_CURVATURE_M',
    'RUCKER_PHANTOM_TARGETS_M',
    'RUCKER_PHANTOM_TARGETS_MM',
    'RUCKER_PHANTOM_TIP_ERRORS_M',
    'RUCKER_PHANTOM_TIP_ERRORS_MM',
    'check_target',
    'is_reachable',
    'required_curvature',
    'tip_frame_error',
    'torus_distance',
    'torus_margin',
]


def _frozen(values: ArrayLike, scale: float = 1.0) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=float) * scale
    arr.setflags(write=False)
    return arr


# Rucker Table I (phantom): target points in the initial tip frame and final tip errors, mm.
RUCKER_PHANTOM_TARGETS_MM = _frozen(
    [
        [-20, -20, 85],
        [0, -20, 85],
        [20, -20, 85],
        [-20, 0, 85],
        [0, 0, 85],
        [20, 0, 85],
        [-20, 20, 85],
        [0, 20, 85],
        [20, 20, 85],
    ]
)
RUCKER_PHANTOM_TIP_ERRORS_MM = _frozen([0.4, 0.2, 0.4, 0.5, 1.3, 0.3, 0.4, 0.3, 0.3])
# Rucker Table II (ex vivo bovine liver), mm.
RUCKER_LIVER_TARGETS_MM = _frozen(
    [[0.0, 0.0, 100.0], [7.5, 7.5, 100], [-7.5, -7.5, 100], [-7.5, 7.5, 100], [7.5, -7.5, 100]]
)
RUCKER_LIVER_TIP_ERRORS_MM = _frozen([0.4, 0.5, 0.1, 0.8, 0.2])

RUCKER_PHANTOM_TARGETS_M = _frozen(RUCKER_PHANTOM_TARGETS_MM, 1e-3)
RUCKER_PHANTOM_TIP_ERRORS_M = _frozen(RUCKER_PHANTOM_TIP_ERRORS_MM, 1e-3)
RUCKER_LIVER_TARGETS_M = _frozen(RUCKER_LIVER_TARGETS_MM, 1e-3)
RUCKER_LIVER_TIP_ERRORS_M = _frozen(RUCKER_LIVER_TIP_ERRORS_MM, 1e-3)

# Rucker §IX-A: fitted radii of curvature, 12.8 cm (phantom) and 40 cm (liver).
RUCKER_PHANTOM_RADIUS_OF_CURVATURE_M = 0.128
RUCKER_LIVER_RADIUS_OF_CURVATURE_M = 0.40


# Rucker Table III (moving targets) lives with the target motion it describes:
# needle_plant.tissue.rucker_deformation_profiles().


def _curvature(k: ArrayLike) -> NDArray[np.float64]:
    k_arr = np.asarray(k, dtype=float)
    if np.any(~np.isfinite(k_arr)) or np.any(k_arr <= 0.0):
        raise PlanningError(f'needle curvature k must be finite and > 0, got {k!s} 1/m')
    return k_arr


def tip_frame_error(
    R: ArrayLike | None, p: ArrayLike | None, target: ArrayLike
) -> NDArray[np.float64]:
    """Target error in the tip frame, e = R^T (target - p) (Rucker eq. 2).

    Args:
        R: Tip orientation, shape (3, 3); None for I.
        p: Tip position, shape (3,) [m]; None for 0.
        target: Target(s), shape (3,) or (n, 3) [m].

    Returns:
        e with the shape of target [m].
    """
    R_arr, p_arr = pose_arrays(R, p, error=PlanningError, finite=False)
    tgt = np.asarray(target, dtype=float)
    if tgt.shape[-1:] != (3,) or tgt.ndim > 2:
        raise PlanningError(f'target must have shape (3,) or (n, 3), got {tgt.shape}')
    # Rucker eq. (2), row-vector form: e^T = (target - p)^T R
    return (tgt - p_arr) @ R_arr


def torus_margin(e: ArrayLike, k: ArrayLike) -> NDArray[np.float64] | float:
    """Left minus right side of Rucker eq. (6) [m^2]; >= 0 means reachable.

    Args:
        e: Tip-frame target error(s), shape (3,) or (n, 3) [m].
        k: Needle curvature [1/m], scalar or broadcastable to (n,).
    """
    e_arr = np.asarray(e, dtype=float)
    if e_arr.shape[-1:] != (3,):
        raise PlanningError(f'e must have shape (3,) or (n, 3), got {e_arr.shape}')
    r = 1.0 / _curvature(k)
    rho = np.hypot(e_arr[..., 0], e_arr[..., 1])
    margin = (rho - r) ** 2 + e_arr[..., 2] ** 2 - r**2  # Rucker eq. (6)
    return float(margin) if np.ndim(margin) == 0 else margin


def torus_distance(e: ArrayLike, k: ArrayLike) -> NDArray[np.float64] | float:
    """Signed distance from the target to the unreachable torus surface [m]; < 0 inside.

    In the half-plane (rho = sqrt(e_x^2 + e_y^2), e_z) the torus tube is the
    circle of radius 1/k centred at (1/k, 0), so the distance is
    |(rho, e_z) - (1/k, 0)| - 1/k; its sign is that of :func:`torus_margin`.
    """
    e_arr = np.asarray(e, dtype=float)
    if e_arr.shape[-1:] != (3,):
        raise PlanningError(f'e must have shape (3,) or (n, 3), got {e_arr.shape}')
    r = 1.0 / _curvature(k)
    rho = np.hypot(e_arr[..., 0], e_arr[..., 1])
    d = np.hypot(rho - r, e_arr[..., 2]) - r
    return float(d) if np.ndim(d) == 0 else d


def required_curvature(e: ArrayLike) -> NDArray[np.float64] | float:
    """Smallest needle curvature [1/m] that puts e on or outside the torus: 2 rho / |e|^2.

    From eq. (6) with r = 1/k: rho^2 + e_z^2 - 2 rho r >= 0, i.e. k >= 2 rho / |e|^2.
    """
    e_arr = np.asarray(e, dtype=float)
    if e_arr.shape[-1:] != (3,):
        raise PlanningError(f'e must have shape (3,) or (n, 3), got {e_arr.shape}')
    rho = np.hypot(e_arr[..., 0], e_arr[..., 1])
    norm2 = np.sum(e_arr**2, axis=-1)
    with np.errstate(divide='ignore', invalid='ignore'):
        k = np.where(norm2 > 0.0, 2.0 * rho / np.where(norm2 > 0.0, norm2, 1.0), np.inf)
    return float(k) if np.ndim(k) == 0 else k


def is_reachable(
    target: ArrayLike,
    k: ArrayLike,
    R: ArrayLike | None = None,
    p: ArrayLike | None = None,
) -> NDArray[np.bool_] | bool:
    """True where the target is ahead of the tip (e_z > 0) and outside the torus (eq. 6).

    Args:
        target: Target(s), shape (3,) or (n, 3) [m].
        k: Needle curvature [1/m].
        R: Tip orientation (3, 3), default I.
        p: Tip position (3,) [m], default 0.
    """
    e = tip_frame_error(R, p, target)
    ok = (np.asarray(torus_margin(e, k)) >= 0.0) & (e[..., 2] > 0.0)
    return bool(ok) if np.ndim(ok) == 0 else ok


def check_target(
    target: ArrayLike,
    k_max_per_m: float,
    R: ArrayLike | None = None,
    p: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Raise unless one target is reachable; return its tip-frame error e (3,) [m].

    Args:
        target: Target, shape (3,) [m].
        k_max_per_m: The needle's natural (largest) curvature [1/m]; pass the
            smallest expected value for a conservative check.
        R: Tip orientation (3, 3), default I.
        p: Tip position (3,) [m], default 0.

    Raises:
        UnreachableTargetError: The target is behind the tip (e_z <= 0) or inside
            the torus; the message gives the depth inside the torus in mm.
    """
    tgt = np.asarray(target, dtype=float)
    if tgt.shape != (3,) or not np.all(np.isfinite(tgt)):
        raise PlanningError(f'target must be a finite array of shape (3,), got {tgt}')
    e = tip_frame_error(R, p, tgt)
    t_mm = np.round(tgt * 1e3, 3).tolist()
    if e[2] <= 0.0:
        raise UnreachableTargetError(
            f'target {t_mm} mm is not ahead of the tip: tip-frame e_z = {e[2] * 1e3:.3f} mm '
            f'must be > 0 mm (short by {-e[2] * 1e3:.3f} mm); the needle only moves forward, '
            f'so choose a deeper target or an entry pose that points at it'
        )
    margin = float(torus_margin(e, k_max_per_m))
    if margin < 0.0:
        inside_mm = -float(torus_distance(e, k_max_per_m)) * 1e3
        r_mm = 1e3 / k_max_per_m
        k_needed = float(required_curvature(e))
        raise UnreachableTargetError(
            f'target {t_mm} mm lies {inside_mm:.3f} mm inside the unreachable torus of '
            f'radius 1/k = {r_mm:.1f} mm (Rucker eq. (6) margin {margin:.3e} m^2 < 0): '
            f'move it at least {inside_mm:.3f} mm away from the torus tube (usually deeper '
            f'or closer to the tip axis), start from an entry pose that points closer to '
            f'it, or use a needle with a curvature of at least {k_needed:.3g} 1/m'
        )
    return e
