"""Exceptions of needle_controller; each message names the offending value and the limit."""

from __future__ import annotations


class NeedleControllerError(Exception):
    """Base class of every needle_controller error."""


class ControllerConfigError(NeedleControllerError, ValueError):
    """A law's parameter is out of range, of the wrong type, or unknown (or the law is unknown)."""


class ControllerInputError(NeedleControllerError, ValueError):
    """An update received unusable input (NaN estimate, wrong shape, no target, bad duty)."""


class OrientationRequiredError(ControllerInputError):
    """The law needs the full tip pose but the estimate carries position only."""
