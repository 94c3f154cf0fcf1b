"""Follow-the-leader shaft record: interpolation, plane crossings, retraction."""

from __future__ import annotations

import math

import numpy as np
import pytest

from needle_plant.errors import KinematicsError
from needle_plant.history import ShaftHistory


def _arc(s: np.ndarray, k: float) -> np.ndarray:
    """Planar arc from the origin along +z bending towards -y (rotation about x)."""
    th = k * s
    return np.stack([np.zeros_like(s), -(1.0 - np.cos(th)) / k, np.sin(th) / k], axis=-1)


def _fill(history: ShaftHistory, s: np.ndarray, p: np.ndarray) -> None:
    R = np.broadcast_to(np.eye(3), (s.size, 3, 3))
    history.extend(s, s / 0.002, p, np.ascontiguousarray(R))


def test_straight_insertion():
    h = ShaftHistory(capacity=8)  # forces several buffer doublings
    s = np.arange(1, 1001) * 4e-6
    h.append(0.0, 0.0, np.zeros(3), np.eye(3))
    _fill(h, s, np.stack([np.zeros_like(s), np.zeros_like(s), s], -1))
    assert len(h) == 1001
    np.testing.assert_allclose(h.crossing_depth(0.0021), [0.0, 0.0, 0.0021], atol=1e-15)
    assert h.crossing_depth(0.0041) is None  # the tip is at 4 mm
    assert h.crossing_depth(-0.001) is None
    np.testing.assert_allclose(h.at_arc_length(0.00123), [0.0, 0.0, 0.00123], atol=1e-15)
    assert h.positions().shape == (1001, 3)


def test_curved_insertion_matches_arc():
    k = 2.5
    h = ShaftHistory()
    s = np.arange(0, 25001) * 4e-6  # 100 mm at 4 um spacing (2 mm/s, 2 ms)
    _fill(h, s, _arc(s, k))
    for z in (0.01, 0.05, 0.09):
        th = math.asin(k * z)
        expected = [0.0, -(1.0 - math.cos(th)) / k, z]
        np.testing.assert_allclose(h.crossing_depth(z), expected, rtol=0, atol=1e-9)
        np.testing.assert_allclose(h.at_arc_length(th / k), expected, rtol=0, atol=1e-9)


def test_at_arc_length_interpolates_linearly():
    h = ShaftHistory()
    h.append(0.0, 0.0, [0.0, 0.0, 0.0], np.eye(3))
    h.append(0.01, 1.0, [0.0, 0.002, 0.01], np.eye(3))
    np.testing.assert_allclose(h.at_arc_length(0.0025), [0.0, 0.0005, 0.0025], atol=1e-15)
    np.testing.assert_allclose(h.at_arc_length(0.01), [0.0, 0.002, 0.01], atol=1e-15)
    with pytest.raises(KinematicsError, match=r'within the recorded arc lengths .* got 0\.02'):
        h.at_arc_length(0.02)
    with pytest.raises(KinematicsError, match='empty'):
        ShaftHistory().at_arc_length(0.0)


def test_no_insertion_replaces_and_retraction_truncates():
    h = ShaftHistory()
    for i in range(5):
        h.append(i * 1e-3, float(i), [0.0, 0.0, i * 1e-3], np.eye(3))
    h.append(4e-3, 5.0, [0.0, 0.0, 4e-3], np.eye(3))  # rotation only: same arc length
    assert len(h) == 5
    assert h.times()[-1] == 5.0
    h.append(2.5e-3, 6.0, [0.0, 0.0, 2.5e-3], np.eye(3))  # retraction
    np.testing.assert_allclose(h.arc_lengths(), [0.0, 1e-3, 2e-3, 2.5e-3])
    assert h.crossing_depth(3e-3) is None
    assert np.all(np.diff(h.arc_lengths()) > 0)
