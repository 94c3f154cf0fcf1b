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
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

__all__ = [
    'Controller',
    'ControllerInput',
    'DesiredPathLike',
    'JointCommand',
    'JointReading',
    'TipEstimate',
]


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
    """

    #: value of the node's `controller_type` parameter that selects this law
    name: str = ''

    @abstractmethod
    def reset(self, t_s: float, joints: JointReading) -> None:
        """Start (or take over) at time t_s with the robot at `joints`."""

    @abstractmethod
    def update(self, inp: ControllerInput) -> JointCommand:
        """Return the joint command for this feedback sample."""

    def parameters(self) -> dict[str, Any]:
        """The law's parameters, SI units, for logs and JSON."""
        return {}
