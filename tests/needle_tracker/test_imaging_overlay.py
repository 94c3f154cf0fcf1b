"""Debug overlay and PNG strips."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from needle_tracker.errors import ImagingError
from needle_tracker.overlay import LEGEND_BGR, render_debug, save_strip


def near(px: np.ndarray, name: str) -> bool:
    # Anti-aliased lines: allow a few grey levels of blending.
    return bool(np.abs(px.astype(int) - np.array(LEGEND_BGR[name])).max() <= 48)


def test_markers_drawn_in_their_colours() -> None:
    img = np.full((128, 96), 40, np.uint8)
    out = render_debug(
        img,
        detection_rc=(30.0, 30.0),
        gate=((64.0, 48.0), 20.0),
        prediction_rc=(90.0, 70.0),
        truth_rc=(60.0, 20.0),
    )
    assert out.shape == (128, 96, 3) and out.dtype == np.uint8
    assert near(out[60, 20], 'truth')
    assert near(out[30, 30], 'detection')
    assert near(out[90, 70], 'prediction')
    ring = out[63:66, 67:70].reshape(-1, 3)  # the gate circle crosses (64, 68)
    assert any(near(px, 'gate') for px in ring) or ring[:, 0].max() > 200
    assert np.all(out[5, 90] == 40)
    np.testing.assert_array_equal(render_debug(img), cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))


def test_nan_markers_are_skipped_and_bad_input_raises() -> None:
    img = np.zeros((32, 32), np.uint8)
    out = render_debug(img, prediction_rc=(np.nan, 3.0), gate=((np.nan, 1.0), 5.0))
    assert not out.any()
    with pytest.raises(ImagingError, match='image_u8'):
        render_debug(np.zeros((8, 8), np.float32))
    with pytest.raises(ImagingError, match='image_u8'):
        render_debug(np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(ImagingError, match='detection_rc'):
        render_debug(img, detection_rc=(1.0,))


def test_save_strip(tmp_path: Path) -> None:
    frames = [render_debug(np.full((20, 30), 10 * i, np.uint8)) for i in range(5)]
    path = save_strip(frames, tmp_path / 'sub' / 'strip.png', columns=3, gap_px=2)
    back = cv2.imread(str(path))
    assert back.shape == (2 * 20 + 2, 3 * 30 + 2 * 2, 3)
    np.testing.assert_array_equal(back[22:42, 32:62], frames[4])
    with pytest.raises(ImagingError, match='at least one'):
        save_strip([], tmp_path / 'x.png')
    with pytest.raises(ImagingError, match='frame 1'):
        save_strip([frames[0], np.zeros((5, 5, 3), np.uint8)], tmp_path / 'x.png')
