"""needle_planner: desired paths, reachability and obstacle clearance (ROS-free core).

See the package README section in the repository README.
"""

from __future__ import annotations

from needle_planner.errors import (
    InfeasiblePathError,
    NeedlePlannerError,
    PlannerConfigError,
    PlanningError,
    UnreachableTargetError,
)
from needle_planner.obstacles import SphereObstacle, clearance, closest_approach
from needle_planner.paths import (
    DepthCurve,
    DesiredPath,
    RuckerHelix,
    RuckerSpiral,
    StraightLine,
    plan_obstacle_path,
    validate_path,
)
from needle_planner.reachability import check_target, is_reachable, tip_frame_error, torus_margin

__all__ = [
    'DepthCurve',
    'DesiredPath',
    'InfeasiblePathError',
    'NeedlePlannerError',
    'PlannerConfigError',
    'PlanningError',
    'RuckerHelix',
    'RuckerSpiral',
    'SphereObstacle',
    'StraightLine',
    'UnreachableTargetError',
    'check_target',
    'clearance',
    'closest_approach',
    'is_reachable',
    'plan_obstacle_path',
    'tip_frame_error',
    'torus_margin',
    'validate_path',
]
