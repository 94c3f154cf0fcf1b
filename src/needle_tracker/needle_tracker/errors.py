"""Exceptions of needle_tracker; each message names the offending value and the limit."""

from __future__ import annotations


class NeedleTrackerError(Exception):
    """Base class of every needle_tracker error."""
