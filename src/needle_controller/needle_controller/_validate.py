"""Parameter checks shared by the laws; every message names the value and the limit."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from needle_controller.errors import ControllerConfigError, ControllerInputError
from needle_plant.kinematics import finite_vector3

#: no SI value of a law's parameters comes near this (speeds <= 1 m/s, curvatures <= 100 1/m,
#: gains, periods): a larger magnitude is a typo or a corrupted file, not a setting
MAX_MAGNITUDE = 1e9


def finite(name: str, value: Any) -> float:
    """Return `value` as float, or raise if it is not a finite real number within
    +-MAX_MAGNITUDE."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ControllerConfigError(f'{name} must be a finite number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ControllerConfigError(f'{name} must be finite, got {value}')
    if abs(value) > MAX_MAGNITUDE:
        raise ControllerConfigError(
            f'{name} must be within +-{MAX_MAGNITUDE:g} (no setting of a law is that large), '
            f'got {value}'
        )
    return value


def positive(name: str, value: Any) -> float:
    """Finite and > 0."""
    value = finite(name, value)
    if value <= 0.0:
        raise ControllerConfigError(f'{name} must be > 0, got {value}')
    return value


def non_negative(name: str, value: Any) -> float:
    """Finite and >= 0."""
    value = finite(name, value)
    if value < 0.0:
        raise ControllerConfigError(f'{name} must be >= 0, got {value}')
    return value


def open_interval(name: str, value: Any, lo: float, hi: float, hi_text: str) -> float:
    """Finite and lo < value < hi."""
    value = finite(name, value)
    if not lo < value < hi:
        raise ControllerConfigError(f'{name} must be > {lo} and < {hi_text}, got {value}')
    return value


def boolean(name: str, value: Any) -> bool:
    """A real bool (a string 'false' would otherwise read as True)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ControllerConfigError(f'{name} must be true or false, got {value!r}')
    return bool(value)


def vector3(name: str, value: Any) -> NDArray[np.float64]:
    """A finite array of shape (3,) from an update's input (ControllerInputError)."""
    return finite_vector3(name, value, error=ControllerInputError)


def path_end(path: Any) -> float | None:
    """End of a path's parameter range: `depth_end_m`, else `s_range[1]`, else None."""
    end = getattr(path, 'depth_end_m', None)
    if end is None:
        s_range = getattr(path, 's_range', None)
        if s_range is not None:
            end = s_range[1]
    return None if end is None else float(end)


def clamp_to_path(path: Any, s: float) -> float:
    """s clipped to the path's `s_range` when it has one (paths refuse s outside it).

    The estimated depth can lie a little before the entry or past the end
    (noise, the last samples before `done`); the path's end value is held there.
    """
    s_range = getattr(path, 's_range', None)
    if s_range is None:
        return float(s)
    return min(max(float(s), float(s_range[0])), float(s_range[1]))
