"""The event-exact ideal sign-law simulation of the Rucker bound study."""

from __future__ import annotations

import math

import numpy as np
import pytest

from needle_bringup.studies.rucker_bound import (
    LAMBDA1_MPS,
    BoundCases,
    draw_cases,
    simulate_ideal_sign_law,
)
from needle_controller.rucker import error_bound
from needle_planner.reachability import torus_margin
from needle_plant.kinematics import error_step


def _brute_force(e0, k, lam2, dt):
    """Fixed-step sign law (Rucker eq. 5) with a tiny step: chattering, but converging."""
    e = np.array(e0, dtype=float)
    while e[2] > 0.0:
        sigma = math.atan2(e[0], -e[1])
        u2 = lam2 * np.sign(sigma)
        e_next = error_step(e, LAMBDA1_MPS, u2, k, dt)
        if e_next[2] <= 0.0:
            # linear interpolation to e_z = 0 inside the last tiny step
            f = e[2] / (e[2] - e_next[2])
            e = e + f * (e_next - e)
            break
        e = e_next
    return float(np.linalg.norm(e))


def test_cases_are_outside_the_torus_and_on_the_manifold():
    c = draw_cases(300, np.random.default_rng(0))
    assert np.all(torus_margin(c.e0_m, c.k_per_m) >= 0.0)
    assert np.all(c.e0_m[:, 0] == 0.0)
    assert np.all(c.e0_m[:, 1] <= 0.0)
    assert np.all((c.e0_m[:, 2] >= 0.0) & (c.e0_m[:, 2] <= 2.0 / c.k_per_m))
    assert np.all((c.lam_bar > 1.0) & (c.lam_bar <= 100.0))
    assert np.all((c.k_per_m >= 1.0) & (c.k_per_m <= 20.0))


def test_event_simulation_matches_fine_fixed_step():
    # Three hand-picked cases, each with at least one helical phase.
    k = np.array([5.0, 12.0, 2.0])
    lam_bar = np.array([3.0, 8.0, 20.0])
    e0 = np.array([[0.0, -0.15, 0.3], [0.0, -0.05, 0.15], [0.0, -0.2, 0.9]])
    cases = BoundCases(k, lam_bar, lam_bar * k * LAMBDA1_MPS, e0)
    exact = simulate_ideal_sign_law(cases)
    for i in range(3):
        brute = _brute_force(e0[i], k[i], cases.lambda2_radps[i], dt=2e-4 / cases.lambda2_radps[i])
        # The fixed-step law chatters by ~lambda2*dt = 2e-4 rad around sigma = 0.
        assert exact[i] == pytest.approx(brute, rel=2e-2, abs=2e-6)


def test_no_violation_of_the_bound_on_a_small_batch():
    cases = draw_cases(120, np.random.default_rng(7))
    min_err = simulate_ideal_sign_law(cases)
    bound = error_bound(cases.lam_bar) / cases.k_per_m
    assert np.all(np.isfinite(min_err))
    assert np.all(min_err <= bound)
    # The bound is conservative but not absurdly so: errors are not all zero.
    assert np.max(min_err / bound) > 1e-3
