"""Pixel <-> tissue mapping of the transverse image plane."""

from __future__ import annotations

import numpy as np
import pytest

from needle_tracker.errors import ImagingError
from needle_tracker.geometry import ImageGeometry


def test_round_trip_vectorised() -> None:
    g = ImageGeometry(200, 300, 0.12e-3, center_x_m=1e-3, center_y_m=-2e-3)
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.02, 0.02, 1000)
    y = rng.uniform(-0.02, 0.02, 1000)
    r, c = g.tissue_to_pixel(x, y)
    x2, y2 = g.pixel_to_tissue(r, c)
    np.testing.assert_allclose(x2, x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(y2, y, rtol=0, atol=1e-12)
    r2, c2 = g.tissue_to_pixel(*g.pixel_to_tissue(r, c))
    np.testing.assert_allclose(c2, c, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r2, r, rtol=0, atol=1e-9)


def test_conventions() -> None:
    g = ImageGeometry()  # 256 x 256 at 0.15 mm
    assert g.shape == (256, 256)
    assert g.fov_x_m == pytest.approx(256 * 0.15e-3)
    assert g.tissue_to_pixel(0.0, 0.0) == (127.5, 127.5)
    # +y runs down the rows (along the beam), +x along the columns.
    r, c = g.tissue_to_pixel(0.15e-3, 0.30e-3)
    assert (r, c) == pytest.approx((129.5, 128.5), abs=1e-9)
    assert isinstance(r, float)
    # Row 0's top edge is the probe face.
    assert g.pixel_to_tissue(-0.5, 0.0)[1] == pytest.approx(g.probe_face_y_m, abs=1e-15)
    assert g.contains_rc(0.0, 255.0) and not g.contains_rc(-0.1, 10.0)


@pytest.mark.parametrize(
    ('kwargs', 'match'),
    [
        ({'width_px': 0}, 'width_px'),
        ({'height_px': 10.5}, 'height_px'),
        ({'pixel_spacing_m': 0.0}, 'pixel_spacing_m'),
        ({'pixel_spacing_m': float('nan')}, 'pixel_spacing_m'),
        ({'center_x_m': float('inf')}, 'center_x_m'),
    ],
)
def test_bad_geometry(kwargs: dict, match: str) -> None:
    with pytest.raises(ImagingError, match=match):
        ImageGeometry(**kwargs)
