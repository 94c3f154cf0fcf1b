"""Fallahi Table 2 columns and the final-error metric."""

from __future__ import annotations

import numpy as np
import pytest

from needle_bringup.metrics import (
    MetricsError,
    axis_metrics,
    count_switches,
    insertion_metrics,
    pool,
)


def test_axis_metrics_known_values():
    m = axis_metrics(np.array([1e-3, -1e-3, 2e-3, 0.0]))
    assert m.mae_mm == pytest.approx(1.0)
    assert m.max_mm == pytest.approx(2.0)
    assert m.rmse_mm == pytest.approx(np.sqrt((1 + 1 + 4) / 4))
    assert m.std_mm == pytest.approx(np.std([1.0, -1.0, 2.0, 0.0]))


def test_rmse_mean_std_identity():
    rng = np.random.default_rng(3)
    e = rng.normal(2e-4, 3e-4, size=500)
    m = axis_metrics(e)
    mean_mm = np.mean(e) * 1e3
    np.testing.assert_allclose(m.rmse_mm**2, mean_mm**2 + m.std_mm**2, rtol=1e-12)


def test_pool_equals_concatenation():
    a, b = np.array([1e-3, 2e-3]), np.array([-3e-3])
    assert pool([a, b]) == axis_metrics(np.array([1e-3, 2e-3, -3e-3]))


@pytest.mark.parametrize('bad', [np.array([]), np.zeros((2, 2)), np.array([np.nan])])
def test_axis_metrics_rejects_bad_input(bad):
    with pytest.raises(MetricsError, match='error_m'):
        axis_metrics(bad)


def test_insertion_metrics_final_error_and_rotation():
    tip = np.array([[0, 0, 0], [0, 0, 0.05], [1e-3, 0, 0.1]], dtype=float)
    des = np.array([[0, 0, 0], [0, 0, 0.05], [0, 0, 0.1]], dtype=float)
    m = insertion_metrics(tip, des, rotation_rad=[0.0, 1.0, -0.5], modes=[1, 1, 3])
    assert m.final_error_mm == pytest.approx(1.0)
    assert m.total_rotation_rad == pytest.approx(2.5)
    assert m.mode_switches == 1
    with pytest.raises(MetricsError, match=r'shape \(n, 3\)'):
        insertion_metrics(tip[:, :2], des[:, :2])


def test_count_switches():
    assert count_switches([1, 1, 2, 3, 3, 1]) == 3
    assert count_switches([2]) == 0
