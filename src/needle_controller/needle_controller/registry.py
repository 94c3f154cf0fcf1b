"""Laws by name, as the controller node's `controller_type` parameter selects them."""

from __future__ import annotations

import inspect
from typing import Any

from needle_controller.base import Controller
from needle_controller.baselines import DutyCycledSpinning, OpenLoop
from needle_controller.errors import ControllerConfigError
from needle_controller.fallahi import FallahiSMC
from needle_controller.rucker import RuckerSMC

__all__ = ['CONTROLLERS', 'make_controller', 'parameter_names']

#: controller_type -> law class
CONTROLLERS: dict[str, type[Controller]] = {
    cls.name: cls for cls in (FallahiSMC, RuckerSMC, OpenLoop, DutyCycledSpinning)
}


def parameter_names(name: str) -> list[str]:
    """The keyword parameters the law `name` accepts."""
    return list(inspect.signature(_lookup(name).__init__).parameters)[1:]


def _lookup(name: str) -> type[Controller]:
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError) as err:
        valid = ', '.join(sorted(CONTROLLERS))
        raise ControllerConfigError(
            f'unknown controller_type {name!r}; valid names: {valid}'
        ) from err


def make_controller(name: str, **params: Any) -> Controller:
    """Build the law `name` with `params` (SI); the constructor validates them.

    Raises:
        ControllerConfigError: unknown name (the message lists the valid
            names), unknown parameter names, or a value out of range.
    """
    cls = _lookup(name)
    known = parameter_names(name)
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise ControllerConfigError(
            f'unknown parameter(s) {unknown} for {name!r}; valid: {", ".join(known)}'
        )
    return cls(**params)
