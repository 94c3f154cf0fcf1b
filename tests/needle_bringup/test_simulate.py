"""The in-process closed loop: same cores as the nodes, checked against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from needle_bringup import builders
from needle_bringup.simulate import LoopConfig, SimulationError, run_insertion
from needle_bringup.studies.fallahi_common import FallahiTrial, run_trial
from needle_controller.registry import make_controller


def _plant(k: float, ideal: bool = False):
    rng = np.random.default_rng(0)
    tissue = builders.make_tissue(None, rng, curvature_per_m=k, inhomogeneity=0.0)
    return builders.make_plant(tissue, ideal_robot=ideal)


def test_open_loop_follows_the_bevel_arc():
    k = 2.5
    plant = _plant(k, ideal=True)
    law = make_controller('open_loop', insertion_speed_mps=2e-3, target_depth_m=0.05)
    cfg = LoopConfig(control_period_s=0.05, duration_s=60.0, feedback='ground_truth')
    r = run_insertion(plant, law, cfg, np.random.default_rng(1))
    s = r.tip_m[:, 2]
    # Arc of radius 1/k bending toward -y (the tip's -y axis), in the y-z plane: Rucker eq. (1).
    theta = np.arcsin(np.clip(s * k, -1, 1))
    np.testing.assert_allclose(r.tip_m[:, 1], -(1 - np.cos(theta)) / k, atol=1e-9)
    np.testing.assert_allclose(r.tip_m[:, 0], 0.0, atol=1e-12)
    assert r.end_reason == 'controller done'
    assert r.tip_m[-1, 2] == pytest.approx(0.05, abs=2e-3 * 0.05 + 1e-4)


def test_duty_cycled_spinning_reduces_curvature():
    k = 2.5
    out = {}
    for duty in (0.0, 0.5):
        plant = _plant(k, ideal=True)
        law = make_controller(
            'duty_cycle_spinning',
            insertion_speed_mps=2e-3,
            duty=duty,
            period_s=2.0,
            target_depth_m=0.06,
        )
        cfg = LoopConfig(control_period_s=0.01, duration_s=60.0, feedback='ground_truth')
        r = run_insertion(plant, law, cfg, np.random.default_rng(2))
        out[duty] = np.hypot(r.tip_m[-1, 0], r.tip_m[-1, 1])
    # Minhas et al.: effective curvature k (1 - duty); deflection ~ k_eff z^2 / 2 for small angles.
    assert out[0.5] / out[0.0] == pytest.approx(0.5, rel=0.1)


def test_fallahi_trial_is_deterministic_for_a_seed():
    trial = FallahiTrial(tissue='fallahi_tissue2', scenario='obstacle')
    a = run_trial(trial, np.random.default_rng([4, 2]))
    b = run_trial(trial, np.random.default_rng([4, 2]))
    np.testing.assert_array_equal(a.tip_m, b.tip_m)
    np.testing.assert_array_equal(a.modes, b.modes)
    c = run_trial(trial, np.random.default_rng([4, 3]))
    assert not np.array_equal(a.tip_m, c.tip_m)


def test_fallahi_loop_steers_back_from_an_offset_start():
    # A 1 deg initial misalignment would leave the tip 2.4 mm off at 140 mm open loop.
    trial = FallahiTrial(misalignment_sigma_rad=math.radians(1.0))
    r = run_trial(trial, np.random.default_rng(11))
    err = np.abs(r.tip_m[:, :2] - r.desired_m[:, :2])
    assert np.max(err[len(err) // 2 :]) < 0.6e-3
    assert r.metrics.total_rotation_rad > 0.0


@pytest.mark.parametrize(
    ('cfg', 'match'),
    [
        (LoopConfig(control_period_s=0.0), 'control_period_s'),
        (LoopConfig(duration_s=-1.0), 'duration_s'),
        (LoopConfig(feedback='magic'), 'feedback'),
    ],
)
def test_bad_loop_config_is_refused(cfg, match):
    law = make_controller('open_loop')
    with pytest.raises(SimulationError, match=match):
        run_insertion(_plant(2.5), law, cfg, np.random.default_rng(0))


@pytest.mark.parametrize('feedback', ['em', 'ultrasound'])
def test_rucker_target_with_sensing_in_the_loop(feedback):
    from needle_bringup.studies.rucker_targets import hit_target

    target = np.array([7.5e-3, -7.5e-3, 0.1])
    r = hit_target(
        'rucker_liver', target, np.random.default_rng(5), inhomogeneity=0.05, feedback=feedback
    )
    assert r.end_reason == 'controller done'
    assert r.metrics.final_error_mm < 1.0  # Rucker Table II: submillimetre
