"""Exceptions of needle_planner; each message names the offending value and the limit."""

from __future__ import annotations


class NeedlePlannerError(Exception):
    """Base class of every needle_planner error."""
