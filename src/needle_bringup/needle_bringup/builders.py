"""Core objects from scenario-level settings: one place that studies (and later nodes) share."""

from __future__ import annotations

from needle_bringup.errors import StudyError
from needle_planner.paths import DesiredPath, StraightLine, plan_obstacle_path
from needle_plant.build import make_plant, make_tissue
from needle_plant.tissue import (
    RuckerDeformationCase,
    get_preset,
    rucker_deformation_profiles,
)

__all__ = [
    'deformation_cases',
    'fallahi_path',
    'make_plant',
    'make_tissue',
    'preset_curvature',
]


def preset_curvature(name: str) -> float:
    """Nominal curvature [1/m] of a tissue preset."""
    return get_preset(name).curvature_per_m


def fallahi_path(scenario: str, *, depth_m: float, k_min_per_m: float) -> DesiredPath:
    """Fallahi's two desired paths: 'straight' (brachytherapy) or 'obstacle' (§4.1)."""
    if scenario == 'straight':
        return StraightLine(depth_m)
    if scenario == 'obstacle':
        return plan_obstacle_path(depth_m=depth_m, k_min_per_m=k_min_per_m)
    raise StudyError(f"scenario must be 'straight' or 'obstacle', got {scenario!r}")


def deformation_cases(insertion_duration_s: float = 17.0) -> list[RuckerDeformationCase]:
    """Rucker Table III: paper numbers and the assumed target motions (see needle_plant.tissue)."""
    return rucker_deformation_profiles(insertion_duration_s=insertion_duration_s)
