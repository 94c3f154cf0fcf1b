"""Exceptions of needle_controller; each message names the offending value and the limit."""

from __future__ import annotations


class NeedleControllerError(Exception):
    """Base class of every needle_controller error."""
