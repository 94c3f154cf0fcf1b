"""One Fallahi trial (§4.1-4.2): tissue, path, PWM sliding-mode control, KF feedback."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from needle_bringup import builders
from needle_bringup.realism import preset
from needle_bringup.simulate import Feedback, InsertionResult, LoopConfig, run_insertion
from needle_controller.registry import make_controller, parameter_names
from needle_plant.params import validate as validate_plant
from needle_plant.plant import NeedlePlant
from needle_plant.realism import PlantRealism, realism_from_params
from needle_plant.tissue import Tissue

# Fallahi §4.2: v = 2 mm/s, depth 140 mm, k in [0.0024, 0.0027] 1/mm, alpha* = beta* = 0.2 rad,
# |tan gamma*| = 1, omega = 0.1, eta = 0.5 mm/s^2, feedback every 0.05 s.
INSERTION_SPEED_MPS = 2e-3
DEPTH_M = 0.140
K_BOUNDS_PER_M = (2.4, 2.7)
FEEDBACK_PERIOD_S = 0.05
#: what every law of a comparison shares with Fallahi's set-up (when it has the parameter)
_SHARED = ('insertion_speed_mps', 'target_depth_m')
#: Fallahi §4.2's parameters of the PWM sliding-mode law (fallahi_pwm_smc), SI
LAW_PARAMS = {
    'k_lo_per_m': K_BOUNDS_PER_M[0],
    'k_hi_per_m': K_BOUNDS_PER_M[1],
    'insertion_speed_mps': INSERTION_SPEED_MPS,
    'alpha_star_rad': 0.2,
    'beta_star_rad': 0.2,
    'tan_gamma_abs': 1.0,
    'omega_per_s': 0.1,
    'eta_mps2': 5e-4,
    'target_depth_m': DEPTH_M,
}


@dataclass
class FallahiTrial:
    """What differs between trials (all drawn from the trial's seed unless given)."""

    tissue: str = 'fallahi_tissue1'
    scenario: str = 'straight'  # or 'obstacle'
    curvature_per_m: float | None = None  # None: drawn uniformly within the preset's range
    inhomogeneity: float = 0.05
    misalignment_sigma_rad: float = np.deg2rad(0.5)
    sensor_sigma_m: float = 2e-4
    feedback: Feedback = 'kf'
    controller_type: str = 'fallahi_pwm_smc'  # any registered law, plug-ins included
    controller_params: dict = field(default_factory=dict)
    realism: str = 'ideal'  # or 'lab' (needle_bringup.realism)
    realism_overrides: dict = field(default_factory=dict)  # node -> params (ablation)
    ideal_robot: bool = False
    control_period_s: float | None = None  # None: the feedback period (Fallahi 4.2)


def plant_realism(params: dict, end_depth_m: float) -> PlantRealism:
    """PlantRealism of plant parameters (validated with the node's own validator)."""
    return realism_from_params(validate_plant(params), end_depth_m)


def realism_params(name: str, tissue: str, overrides: dict | None = None) -> tuple[dict, dict]:
    """(plant params, tracker params) of a realism preset with per-node overrides applied."""
    nodes = preset(name, tissue)
    for node, values in (overrides or {}).items():
        nodes.setdefault(node, {}).update(values)
    return nodes.get('needle_plant', {}), nodes.get('needle_tracker', {})


def plant_with_realism(
    tissue: Tissue,
    realism: PlantRealism,
    realism_rng: np.random.Generator | None,
    **pose: Any,
) -> NeedlePlant:
    """builders.make_plant with the realism models and their randomness.

    Args:
        tissue: the tissue the needle enters.
        realism: the disturbance models (:func:`plant_realism`).
        realism_rng: draws the seeds of the per-needle randomness, then of the displacement
            field (in this order: the trials' seeds depend on it); None: seed 0.
        **pose: the other make_plant arguments (alpha0_rad, beta0_rad, ideal_robot).
    """
    if realism_rng is None:
        realism_rng = np.random.default_rng(0)
    return builders.make_plant(
        tissue,
        **pose,
        realism=realism,
        rng=np.random.default_rng(realism_rng.integers(2**63)),
        field_rng=np.random.default_rng(realism_rng.integers(2**63)),
    )


def rig_plant(
    tissue: Tissue,
    plant_params: dict,
    end_depth_m: float,
    realism_rng: np.random.Generator | None,
    *,
    alpha0_rad: float = 0.0,
    beta0_rad: float = 0.0,
    ideal_robot: bool = False,
) -> NeedlePlant:
    """The plant of a set-up: the realism models of `plant_params` (:func:`plant_realism` to
    `end_depth_m` [m]) and the rig's systematic entry tilt (0 in ideal) added to the drawn
    misalignment `alpha0_rad`, `beta0_rad` [rad]; `realism_rng` as :func:`plant_with_realism`."""
    real = plant_realism(plant_params, end_depth_m)
    return plant_with_realism(
        tissue,
        real,
        realism_rng,
        alpha0_rad=alpha0_rad + plant_params.get('entry_tilt_alpha_rad', 0.0),
        beta0_rad=beta0_rad + plant_params.get('entry_tilt_beta_rad', 0.0),
        ideal_robot=ideal_robot,
    )


def run_trial(
    trial: FallahiTrial, rng: np.random.Generator, realism_rng: np.random.Generator | None = None
) -> InsertionResult:
    """One trial. ``realism_rng`` draws the realism models' randomness (per-needle curvature,
    bending noise, the displacement field) apart from ``rng``, so ``ideal`` trials draw from
    ``rng`` exactly as before the models existed."""
    tissue = builders.make_tissue(
        trial.tissue, rng, curvature_per_m=trial.curvature_per_m, inhomogeneity=trial.inhomogeneity
    )
    alpha0, beta0 = rng.normal(0.0, trial.misalignment_sigma_rad, size=2)
    plant_p, tracker_p = realism_params(trial.realism, trial.tissue, trial.realism_overrides)
    plant = rig_plant(
        tissue,
        plant_p,
        DEPTH_M,
        realism_rng,
        alpha0_rad=alpha0,
        beta0_rad=beta0,
        ideal_robot=trial.ideal_robot,
    )
    path = builders.fallahi_path(trial.scenario, depth_m=DEPTH_M, k_min_per_m=K_BOUNDS_PER_M[0])
    params = dict(LAW_PARAMS)
    if trial.controller_type != 'fallahi_pwm_smc':
        # another law on the same trials: the insertion of Fallahi 4.2 where it takes one
        own = parameter_names(trial.controller_type)
        params = {k: v for k, v in params.items() if k in own and k in _SHARED}
    params.update(trial.controller_params)
    controller = make_controller(trial.controller_type, **params)
    sigma = trial.sensor_sigma_m
    cfg = LoopConfig(
        control_period_s=trial.control_period_s or FEEDBACK_PERIOD_S,
        duration_s=1.3 * DEPTH_M / INSERTION_SPEED_MPS,
        feedback=trial.feedback,
        sensor_sigma_m=(sigma, sigma, sigma),
        depth_end_m=DEPTH_M,
        tracker_params=tracker_p,
    )
    return run_insertion(plant, controller, cfg, rng, path=path)
