"""Exceptions of needle_planner; each message names the offending value and the limit."""

from __future__ import annotations


class NeedlePlannerError(Exception):
    """Base class of every needle_planner error."""


class PlanningError(NeedlePlannerError, ValueError):
    """Bad arguments to a planner function (shapes, signs, ranges)."""


class InfeasiblePathError(PlanningError):
    """A path violates, or cannot be made to meet, a curvature or clearance constraint."""


class UnreachableTargetError(PlanningError):
    """A target point lies inside the unreachable torus (Rucker eq. 6) or behind the tip."""


class PlannerConfigError(NeedlePlannerError, ValueError):
    """Bad planner node parameters, or a plan they ask for that is infeasible or unreachable."""
