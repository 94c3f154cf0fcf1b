"""Exceptions of needle_tracker; each message names the offending value and the limit."""

from __future__ import annotations


class NeedleTrackerError(Exception):
    """Base class of every needle_tracker error."""


class TrackerConfigError(NeedleTrackerError, ValueError):
    """Bad filter or sensor parameters (shapes, signs, non-finite values, time steps)."""


class MeasurementError(NeedleTrackerError, ValueError):
    """A measurement that cannot be used (NaN, wrong shape); the filter counts and skips it."""


class DetectorInputError(NeedleTrackerError, ValueError):
    """An image or prior the needle detector cannot use (dtype, shape, non-finite values)."""


class ImagingError(NeedleTrackerError, ValueError):
    """Bad image geometry, imager parameters or images handed to the imaging/overlay code."""
