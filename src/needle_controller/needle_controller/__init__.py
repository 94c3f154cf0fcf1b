"""needle_controller: switchable needle-steering laws (ROS-free core).

Fallahi et al. four-mode PWM sliding-mode control (:mod:`.fallahi`), Rucker et
al. sliding-mode control (:mod:`.rucker`), baselines (:mod:`.baselines`), all
behind the :class:`~needle_controller.base.Controller` interface and selected
by name through :func:`~needle_controller.registry.make_controller`.
"""

from needle_controller.base import (
    Controller,
    ControllerInput,
    DesiredPathLike,
    JointCommand,
    JointReading,
    TipEstimate,
)
from needle_controller.baselines import DutyCycledSpinning, OpenLoop
from needle_controller.errors import (
    ControllerConfigError,
    ControllerInputError,
    NeedleControllerError,
    OrientationRequiredError,
)
from needle_controller.fallahi import FallahiGains, FallahiSMC
from needle_controller.registry import CONTROLLERS, make_controller
from needle_controller.rucker import RuckerSMC, error_bound

__all__ = [
    'CONTROLLERS',
    'Controller',
    'ControllerConfigError',
    'ControllerInput',
    'ControllerInputError',
    'DesiredPathLike',
    'DutyCycledSpinning',
    'FallahiGains',
    'FallahiSMC',
    'JointCommand',
    'JointReading',
    'NeedleControllerError',
    'OpenLoop',
    'OrientationRequiredError',
    'RuckerSMC',
    'TipEstimate',
    'error_bound',
    'make_controller',
]
