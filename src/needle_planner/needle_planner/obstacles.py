"""Obstacles in the tissue frame and the clearance of a path from them.

Frames and units: tissue frame (origin at the entry point, z along the nominal
insertion, y in-plane, x out-of-plane), metres.

A path that stays in the y-z plane (x_d = 0) passing a sphere centred in that
plane has the same clearance as it would from the sphere's great circle in the
y-z plane, which is the obstacle picture of Fallahi §4.1.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from needle_planner.errors import PlanningError

if TYPE_CHECKING:
    from needle_planner.paths import DesiredPath

__all__ = ['SphereObstacle', 'clearance', 'closest_approach']

# Sample spacing of the coarse search is one part in this of the path's s range;
# the minimum is then refined with a bounded scalar search between neighbours.
_COARSE_SAMPLES = 4001


@dataclass(frozen=True)
class SphereObstacle:
    """A spherical obstacle (a vessel, a nerve, a bone section) to be avoided.

    Attributes:
        center_m: Centre in the tissue frame, shape (3,) [m].
        radius_m: Radius [m], > 0.
    """

    center_m: NDArray[np.float64]
    radius_m: float

    def __post_init__(self) -> None:
        center = np.asarray(self.center_m, dtype=float)
        if center.shape != (3,) or not np.all(np.isfinite(center)):
            raise PlanningError(
                f'SphereObstacle.center_m must be a finite array of shape (3,), '
                f'got shape {center.shape} with values {center}'
            )
        if not np.isfinite(self.radius_m) or self.radius_m <= 0.0:
            raise PlanningError(f'SphereObstacle.radius_m must be > 0, got {self.radius_m} m')
        center.setflags(write=False)
        object.__setattr__(self, 'center_m', center)
        object.__setattr__(self, 'radius_m', float(self.radius_m))

    def signed_distance(self, points_m: ArrayLike) -> NDArray[np.float64] | float:
        """Distance from points to the sphere surface [m]; negative inside.

        Args:
            points_m: Points, shape (3,) or (n, 3) [m].

        Returns:
            A float for one point, else shape (n,) [m].
        """
        pts = np.asarray(points_m, dtype=float)
        if pts.shape[-1:] != (3,) or pts.ndim > 2:
            raise PlanningError(f'points_m must have shape (3,) or (n, 3), got {pts.shape}')
        d = np.linalg.norm(pts - self.center_m, axis=-1) - self.radius_m
        return float(d) if pts.ndim == 1 else d


def closest_approach(path: DesiredPath, obstacle: SphereObstacle) -> tuple[float, float]:
    """Minimum distance from a path to an obstacle surface and where it occurs.

    A dense search over the path parameter is refined by a bounded scalar
    minimisation between the neighbours of the best sample, so the result is
    accurate to ~1e-9 of the path length, not to the sample spacing.

    Args:
        path: Any :class:`~needle_planner.paths.DesiredPath`.
        obstacle: The obstacle.

    Returns:
        (clearance_m, s_at_min): the signed distance [m] (negative when the path
        enters the obstacle) and the path parameter where it is smallest
        (depth [m] or time [s]).
    """
    s0, s1 = path.s_range
    s = np.linspace(s0, s1, _COARSE_SAMPLES)
    d = np.asarray(obstacle.signed_distance(path.position(s)))
    i = int(np.argmin(d))
    lo, hi = s[max(i - 1, 0)], s[min(i + 1, s.size - 1)]
    best_s, best_d = float(s[i]), float(d[i])
    if hi > lo:
        res = minimize_scalar(
            lambda t: obstacle.signed_distance(path.position(float(t))),
            bounds=(lo, hi),
            method='bounded',
            options={'xatol': 1e-12 * max(abs(s1 - s0), 1.0)},
        )
        if res.success and float(res.fun) < best_d:
            best_s, best_d = float(res.x), float(res.fun)
    return best_d, best_s


def clearance(path: DesiredPath, obstacle: SphereObstacle) -> float:
    """Minimum distance from the path to the obstacle surface [m]; negative if it collides."""
    return closest_approach(path, obstacle)[0]
