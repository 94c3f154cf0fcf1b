"""Exceptions of needle_plant; each message names the offending value and the limit."""

from __future__ import annotations


class NeedlePlantError(Exception):
    """Base class of every needle_plant error."""


class KinematicsError(NeedlePlantError, ValueError):
    """Bad arguments to the kinematics functions (shapes, negative steps)."""


class TissueError(NeedlePlantError, ValueError):
    """Bad tissue parameters (curvature, layers, motion profiles)."""


class RobotError(NeedlePlantError, ValueError):
    """Bad robot parameters or commands (limits, gains, NaN set-points)."""


class PlantConfigError(NeedlePlantError, ValueError):
    """Bad plant node / PlantSim parameters (names the parameter, the value and the limit)."""


class CommandError(NeedlePlantError, ValueError):
    """A joint command the plant refuses (non-finite values, beyond the robot limits)."""
