"""Tissue presets, curvature vs depth, and target motion profiles."""

from __future__ import annotations

import math

import numpy as np
import pytest

from needle_plant.errors import TissueError
from needle_plant.tissue import (
    PRESETS,
    MotionProfile,
    RampHoldMotion,
    Tissue,
    TissuePreset,
    get_preset,
    rucker_deformation_profiles,
)

DEPTHS = np.linspace(0.0, 0.2, 20001)  # 10 um spacing


def test_preset_values():
    t1, t2 = get_preset('fallahi_tissue1'), get_preset('fallahi_tissue2')
    for p in (t1, t2):
        assert 2.4 <= p.curvature_per_m <= 2.7
        assert p.curvature_range_per_m == (2.4, 2.7)
    assert t1.curvature_per_m < t2.curvature_per_m  # softer tissue bends the needle less
    assert t1.youngs_modulus_pa == 25e3
    assert t2.youngs_modulus_pa == 40e3
    assert get_preset('rucker_phantom').curvature_per_m == pytest.approx(1 / 0.128)
    assert get_preset('rucker_liver').curvature_per_m == pytest.approx(2.5)
    assert set(PRESETS) == {'fallahi_tissue1', 'fallahi_tissue2', 'rucker_phantom', 'rucker_liver'}


def test_unknown_preset_lists_names():
    with pytest.raises(TissueError, match=r"unknown tissue preset 'liver'.*rucker_liver"):
        get_preset('liver')


def test_bad_preset_values():
    with pytest.raises(TissueError, match=r'curvature_per_m must be >= 0, got -2\.0'):
        TissuePreset('x', -2.0, (0.0, 1.0), None, '')
    with pytest.raises(TissueError, match='lo <= nominal <= hi'):
        TissuePreset('x', 3.0, (1.0, 2.0), None, '')


def test_uniform_tissue_is_constant():
    t = Tissue('rucker_liver')
    assert t.is_uniform
    np.testing.assert_array_equal(t.curvature(DEPTHS), 2.5)
    assert t.curvature(0.05) == 2.5
    assert Tissue(curvature_per_m=4.0).curvature(0.1) == 4.0
    assert Tissue('rucker_liver', curvature_per_m=3.0).curvature(0.1) == 3.0


def _inhomogeneous(seed: int, amp: float = 0.05) -> Tissue:
    return Tissue('fallahi_tissue1', inhomogeneity=amp, rng=np.random.default_rng(seed))


def test_inhomogeneity_reproducible_bounded_smooth():
    a, b, c = _inhomogeneous(4), _inhomogeneous(4), _inhomogeneous(5)
    ka, kb, kc = a.curvature(DEPTHS), b.curvature(DEPTHS), c.curvature(DEPTHS)
    np.testing.assert_array_equal(ka, kb)
    assert np.max(np.abs(ka - kc)) > 0.01
    k0 = 2.45
    assert np.all(np.abs(ka - k0) <= 0.05 * k0 + 1e-15)
    assert np.max(np.abs(ka - k0)) > 0.01 * k0  # the variation is really there
    # Smooth: |dk/dz| no more than a wavelength-10-mm sinusoid of full amplitude allows.
    grad = np.abs(np.diff(ka) / np.diff(DEPTHS))
    assert grad.max() <= 0.05 * k0 * 2 * math.pi / 0.010
    assert grad.max() <= a.max_curvature_gradient_per_m2()


def test_scalar_and_array_paths_agree():
    t = Tissue(
        'fallahi_tissue2',
        inhomogeneity=0.1,
        rng=np.random.default_rng(1),
        layers=[(0.02, 1.3), (0.05, 0.7)],
    )
    z = np.linspace(-0.01, 0.1, 301)
    scalar = np.array([t.curvature(float(zi)) for zi in z])
    np.testing.assert_allclose(t.curvature(z), scalar, rtol=1e-14, atol=0)
    assert isinstance(t.curvature(0.03), float)


def test_full_inhomogeneity_never_negative():
    t = _inhomogeneous(8, amp=1.0)
    assert np.all(t.curvature(DEPTHS) >= 0.0)


def test_layers_smooth_steps():
    t = Tissue(curvature_per_m=2.0, layers=[(0.03, 1.5), (0.06, 0.5)], layer_transition_m=1e-3)
    assert t.curvature(0.0) == pytest.approx(2.0, rel=1e-12)
    assert t.curvature(0.045) == pytest.approx(3.0, rel=1e-9)
    assert t.curvature(0.1) == pytest.approx(1.0, rel=1e-12)
    assert t.curvature(0.03) == pytest.approx(2.5, rel=1e-9)  # midway through the step
    k = t.curvature(DEPTHS)
    grad = np.abs(np.diff(k) / np.diff(DEPTHS))
    # tanh step of height 1 (x k0 = 2) and width 1 mm: slope at most 2 / (2 * 1 mm).
    assert grad.max() <= 1000.0 * 1.0001
    assert grad.max() <= t.max_curvature_gradient_per_m2()


def test_bad_tissue_inputs():
    with pytest.raises(TissueError, match=r'curvature_per_m must be >= 0, got -2\.0'):
        Tissue(curvature_per_m=-2.0)
    with pytest.raises(TissueError, match='curvature_per_m must be finite, got nan'):
        Tissue(curvature_per_m=float('nan'))
    with pytest.raises(TissueError, match='needs a preset or curvature_per_m'):
        Tissue()
    with pytest.raises(TissueError, match=r'inhomogeneity must be in \[0, 1\].*got 1\.5'):
        Tissue('rucker_liver', inhomogeneity=1.5, rng=np.random.default_rng(0))
    with pytest.raises(TissueError, match=r'needs rng, a numpy\.random\.Generator, got NoneType'):
        Tissue('rucker_liver', inhomogeneity=0.05)
    with pytest.raises(TissueError, match=r'strictly increasing.*layers\[1\] starts at 0\.01 m'):
        Tissue('rucker_liver', layers=[(0.02, 1.0), (0.01, 2.0)])
    with pytest.raises(TissueError, match=r'layers\[0\] curvature_factor must be >= 0, got -1'):
        Tissue('rucker_liver', layers=[(0.02, -1.0)])
    with pytest.raises(TissueError, match=r'layers\[0\] start_depth_m must be finite, got nan'):
        Tissue('rucker_liver', layers=[(float('nan'), 1.0)])
    with pytest.raises(TissueError, match='depth_m must be finite, got nan'):
        Tissue('rucker_liver').curvature(float('nan'))
    with pytest.raises(TissueError, match='depth_m must be finite'):
        Tissue('rucker_liver').curvature(np.array([0.0, np.inf]))


def test_rucker_table_iii_profiles():
    cases = rucker_deformation_profiles()
    assert [c.trial for c in cases] == [1, 2, 3, 4]
    mags = [c.motion.displacement(17.0) for c in cases]
    np.testing.assert_allclose(
        [np.linalg.norm(m) for m in mags], [9.1e-3, 6.5e-3, 11.3e-3, 10.3e-3], rtol=1e-12
    )
    for c, m in zip(cases, mags, strict=True):
        assert c.target_displacement_m == pytest.approx(np.linalg.norm(m))
        assert m[1] < 0 and abs(m[1]) >= 0.9 * np.linalg.norm(m)  # mostly "downward" -y
        np.testing.assert_array_equal(c.motion.displacement(0.0), 0.0)
        assert 0 < c.motion.t_start_s < c.motion.t_end_s < 17.0


def test_motion_profiles():
    ramp = MotionProfile.ramp_hold([0.0, -0.01, 0.0], 2.0, 6.0)
    np.testing.assert_allclose(ramp.displacement(4.0), [0.0, -0.005, 0.0], atol=1e-15)
    np.testing.assert_allclose(ramp.displacement(10.0), [0.0, -0.01, 0.0], atol=1e-15)
    t = np.linspace(0, 8, 8001)
    d = ramp.displacement(t)
    assert d.shape == (8001, 3)
    v = np.diff(d[:, 1]) / np.diff(t)
    assert abs(v[0]) < 1e-12 and abs(v[-1]) < 1e-12  # starts and ends at rest
    sin = MotionProfile.sinusoid([0.0, 0.0, 0.002], 4.0)
    np.testing.assert_allclose(sin.displacement(1.0), [0.0, 0.0, 0.002], atol=1e-15)
    np.testing.assert_allclose(sin.displacement(2.0), [0.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_array_equal(MotionProfile.none().displacement([1.0, 2.0]), np.zeros((2, 3)))
    tissue = Tissue('rucker_phantom', motion=ramp)
    np.testing.assert_allclose(tissue.target_displacement(6.0), [0.0, -0.01, 0.0])
    with pytest.raises(TissueError, match=r't_end_s must be > t_start_s = 2\.0 s, got 1\.0 s'):
        RampHoldMotion([0, 0, 0.01], 2.0, 1.0)
    with pytest.raises(TissueError, match=r'amplitude_m must have shape \(3,\), got \(2,\)'):
        MotionProfile.sinusoid([0.0, 0.01], 4.0)
    with pytest.raises(TissueError, match=r'period_s must be > 0, got 0\.0'):
        MotionProfile.sinusoid([0.0, 0.0, 0.01], 0.0)
