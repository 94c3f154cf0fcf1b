"""The one interface every steering law implements, so a node can switch laws at run time.

A law sees what a controller node sees on its topics: the latest tip estimate
(`/needle/tip_estimate`), the robot's joint readings (`/needle/joint_states`),
the desired path and target from the planner, and the time; it returns a
joint command (`/needle/joint_commands`: per joint a position set-point or a
velocity, NaN = unused) plus its internals for `/needle/controller/state`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = [
    'REQUIREMENTS',
    'Controller',
    'ControllerInput',
    'DesiredPathLike',
    'JointCommand',
    'JointReading',
    'TipEstimate',
    'missing_requirement',
]

#: what a law may declare in :attr:`Controller.requires`, and what it means
REQUIREMENTS: dict[str, str] = {
    'orientation': 'the tip orientation in the estimate (needle_tracker feedback em or '
    'ground_truth, or ultrasound with orientation: true)',
    'path': 'the desired path (/needle/desired_path; needle_planner path other than none)',
    'target_or_path': 'a target or a path (/needle/target, /needle/desired_path; with a path '
    'and no target, the path is tracked when it is time-parametrised, else its end point is '
    'the target)',
}


@dataclass(frozen=True)
class TipEstimate:
    """Tip estimate in the tissue frame.

    Attributes:
        position_m: tip position, shape (3,) [m].
        velocity_mps: tip velocity, shape (3,) [m/s].
        rotation: tip orientation R (tissue <- tip), shape (3, 3), or None when
            the sensing gives position only (2D ultrasound + KF).
        stamp_s: time of the estimate [s].
    """

    position_m: NDArray[np.float64]
    velocity_mps: NDArray[np.float64]
    rotation: NDArray[np.float64] | None = None
    stamp_s: float = 0.0


@dataclass(frozen=True)
class JointReading:
    """Encoder readings of the robot: insertion stage [m, m/s], rotation stage [rad, rad/s]."""

    insertion_m: float
    rotation_rad: float
    insertion_velocity_mps: float = 0.0
    rotation_velocity_radps: float = 0.0


@dataclass(frozen=True)
class JointCommand:
    """A command for the two joints; NaN marks the unused field of each joint.

    `done` is set when the law's end condition holds (e.g. Rucker's e_z <= 0);
    `state` carries labelled internals (sigma, sliding surfaces, duty cycles,
    mode, total rotation) in SI units for `/needle/controller/state`.
    """

    insertion_velocity_mps: float = math.nan
    rotation_position_rad: float = math.nan
    rotation_velocity_radps: float = math.nan
    insertion_position_m: float = math.nan
    done: bool = False
    state: dict[str, float] = field(default_factory=dict)


class DesiredPathLike(Protocol):
    """What a law needs from the planner's path (see needle_planner.paths)."""

    time_parametrized: bool

    def position(self, s: float) -> NDArray[np.float64]:
        """Desired point [m]; s is depth z [m] (or time [s] if time-parametrised)."""

    def derivative(self, s: float, order: int = 1) -> NDArray[np.float64]:
        """d^order position / ds^order."""


@dataclass(frozen=True)
class ControllerInput:
    """Everything a law may use at one update."""

    t_s: float
    estimate: TipEstimate
    joints: JointReading
    path: DesiredPathLike | None = None
    target_m: NDArray[np.float64] | None = None


class Controller(ABC):
    """Base of every steering law.

    `reset` is called once before the first update (and when a law is switched
    in, with the joints at that moment, so it can take over bumplessly);
    `update` is called at each feedback sample and must be cheap (no
    allocation-heavy maths beyond a few small arrays).

    The contract a law keeps (checked for every registered law by
    tests/needle_controller/test_law_contract.py; docs/extending.md walks through it):

    - ``name``: a unique, non-empty snake_case value of the node's ``controller_type``;
    - ``requires``: the inputs it cannot run without, keys of :data:`REQUIREMENTS`; the
      controller node refuses to switch to it (and ``needle run`` refuses a scenario) when one
      is missing, with the reason;
    - ``__init__`` takes keyword-only parameters, each with a default, in SI units whose
      names say the unit (``_m``, ``_mps``, ``_rad``, ``_s``, ``_per_m``, ...; dimensionless
      ones are ratios or counts: list the float ones in ``dimensionless``), each documented
      by an ``Args:`` entry of the class
      docstring; it validates them and raises ControllerConfigError naming the value and the
      limit (the node's parameters ``<name>.<parameter>`` are derived from this signature);
    - ``update`` returns a JointCommand; ``parameters()`` returns the SI parameters (the
      constructor stores its checked values in ``self._params``, which the base returns).
    """

    #: value of the node's `controller_type` parameter that selects this law
    name: str = ''
    #: the inputs the law needs (keys of REQUIREMENTS)
    requires: frozenset[str] = frozenset()
    #: float parameters without a unit (ratios), exempt from the unit-suffix rule
    dimensionless: tuple[str, ...] = ()

    @abstractmethod
    def reset(self, t_s: float, joints: JointReading) -> None:
        """Start (or take over) at time t_s with the robot at `joints`."""

    @abstractmethod
    def update(self, inp: ControllerInput) -> JointCommand:
        """Return the joint command for this feedback sample."""

    #: the checked constructor parameters (SI); a law's ``__init__`` sets its own dict
    _params: Mapping[str, Any] = MappingProxyType({})

    def parameters(self) -> dict[str, Any]:
        """The law's parameters (SI units), as given to the constructor, for logs and JSON: a
        copy of ``_params``."""
        return dict(self._params)


def missing_requirement(
    name: str,
    requires: frozenset[str],
    *,
    has_path: bool,
    has_target: bool,
    has_orientation: bool | None,
) -> str | None:
    """Why law `name` cannot run on these inputs (naming the input), or None if it can.

    Args:
        name: the law's controller_type (for the message).
        requires: the law's :attr:`Controller.requires`.
        has_path: a desired path is there.
        has_target: a target is there.
        has_orientation: the estimates carry the tip orientation (None: not known yet).
    """
    unknown = sorted(requires - set(REQUIREMENTS))
    if unknown:
        return f'{name} declares unknown requirement(s) {unknown}; known: {sorted(REQUIREMENTS)}'
    if 'path' in requires and not has_path:
        return f'{name} needs the desired path (/needle/desired_path), none received'
    if 'target_or_path' in requires and not (has_target or has_path):
        return f'{name} needs a target or a path (/needle/target, /needle/desired_path)'
    if 'orientation' in requires and has_orientation is False:
        return (
            f'{name} needs the tip orientation, but the estimates carry position only '
            '(tracker orientation false)'
        )
    return None
