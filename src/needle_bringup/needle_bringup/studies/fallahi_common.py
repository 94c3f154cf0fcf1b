"""One Fallahi trial (§4.1-4.2): tissue, path, PWM sliding-mode control, KF feedback."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from needle_bringup import builders
from needle_bringup.simulate import InsertionResult, LoopConfig, run_insertion
from needle_controller.registry import make_controller

# Fallahi §4.2: v = 2 mm/s, depth 140 mm, k in [0.0024, 0.0027] 1/mm, alpha* = beta* = 0.2 rad,
# |tan gamma*| = 1, omega = 0.1, eta = 0.5 mm/s^2, feedback every 0.05 s.
INSERTION_SPEED_MPS = 2e-3
DEPTH_M = 0.140
K_BOUNDS_PER_M = (2.4, 2.7)
FEEDBACK_PERIOD_S = 0.05


@dataclass
class FallahiTrial:
    """What differs between trials (all drawn from the trial's seed unless given)."""

    tissue: str = 'fallahi_tissue1'
    scenario: str = 'straight'  # or 'obstacle'
    curvature_per_m: float | None = None  # None: drawn uniformly within the preset's range
    inhomogeneity: float = 0.05
    misalignment_sigma_rad: float = np.deg2rad(0.5)
    sensor_sigma_m: float = 2e-4
    feedback: str = 'kf'
    controller_params: dict = field(default_factory=dict)


def run_trial(trial: FallahiTrial, rng: np.random.Generator) -> InsertionResult:
    tissue = builders.make_tissue(
        trial.tissue, rng, curvature_per_m=trial.curvature_per_m, inhomogeneity=trial.inhomogeneity
    )
    alpha0, beta0 = rng.normal(0.0, trial.misalignment_sigma_rad, size=2)
    plant = builders.make_plant(tissue, alpha0_rad=alpha0, beta0_rad=beta0)
    path = builders.fallahi_path(trial.scenario, depth_m=DEPTH_M, k_min_per_m=K_BOUNDS_PER_M[0])
    params = {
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
    params.update(trial.controller_params)
    controller = make_controller('fallahi_pwm_smc', **params)
    sigma = trial.sensor_sigma_m
    cfg = LoopConfig(
        control_period_s=FEEDBACK_PERIOD_S,
        duration_s=1.3 * DEPTH_M / INSERTION_SPEED_MPS,
        feedback=trial.feedback,
        sensor_sigma_m=(sigma, sigma, sigma),
        depth_end_m=DEPTH_M,
    )
    return run_insertion(plant, controller, cfg, rng, path=path)
