"""Exceptions of needle_bringup; each message names the offending value and the limit."""

from __future__ import annotations


class NeedleBringupError(Exception):
    """Base class of every needle_bringup error."""


class StudyError(NeedleBringupError, ValueError):
    """A study was asked for something it cannot do (bad argument values)."""
