"""Simulated transverse B-mode frames: geometry of the truth, appearance, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from needle_plant.history import ShaftHistory
from needle_tracker.errors import ImagingError
from needle_tracker.geometry import ImageGeometry
from needle_tracker.imaging import ImagerParams, UltrasoundImager


def straight(x_m: float, y_m: float, depth_m: float = 0.05) -> ShaftHistory:
    h = ShaftHistory()
    z = np.linspace(0.0, depth_m, 501)
    p = np.stack([np.full(z.size, x_m), np.full(z.size, y_m), z], axis=1)
    h.extend(z.copy(), z / 2e-3, p, np.broadcast_to(np.eye(3), (z.size, 3, 3)).copy())
    return h


def imager(seed: int = 0, **kw: object) -> UltrasoundImager:
    return UltrasoundImager(ImageGeometry(), ImagerParams(**kw), rng=np.random.default_rng(seed))


X, Y = 1.2e-3, -3.0e-3
TIP = np.array([X, Y, 0.05])


def test_truth_of_straight_insertion() -> None:
    im = imager()
    fr = im.render(straight(X, Y), TIP)
    assert fr.probe_depth_m == pytest.approx(0.05 - 2e-3)
    # (127.5, 127.5) + (y, x) / 0.15 mm
    assert fr.truth_rc == pytest.approx((127.5 - 20.0, 127.5 + 8.0), abs=1e-9)
    np.testing.assert_allclose(fr.truth_p_m, [X, Y, 0.048], atol=1e-12)
    assert fr.image.dtype == np.uint8 and fr.image.shape == (256, 256)
    assert fr.needle_visible and not fr.dropped


def test_truth_follows_a_tilted_shaft() -> None:
    h = ShaftHistory()
    z = np.linspace(0.0, 0.05, 501)
    p = np.stack([0.02 * z, -0.1 * z, z], axis=1)
    h.extend(z.copy(), z, p, np.broadcast_to(np.eye(3), (z.size, 3, 3)).copy())
    fr = imager().render(h, p[-1], probe_depth_m=0.03)
    g = ImageGeometry()
    assert fr.truth_rc == pytest.approx(g.tissue_to_pixel(0.02 * 0.03, -0.1 * 0.03), abs=1e-9)


def test_nothing_drawn_beyond_the_tip() -> None:
    h = straight(X, Y)
    seed_frames = []
    for z in (0.051, 0.08):
        fr = imager(5).render(h, TIP, probe_depth_m=z)
        assert fr.truth_rc is None and fr.truth_p_m is None and not fr.needle_visible
        seed_frames.append(fr.image)
    # Same seed, plane beyond the tip: the same needle-free background.
    np.testing.assert_array_equal(seed_frames[0], seed_frames[1])
    with_needle = imager(5).render(h, TIP, probe_depth_m=0.04).image
    assert np.any(with_needle != seed_frames[0])


def test_outside_the_field_of_view_is_not_drawn() -> None:
    fr = imager().render(straight(0.03, 0.0), np.array([0.03, 0.0, 0.05]))
    assert fr.truth_rc is None


def test_seeded_reproducibility() -> None:
    h = straight(X, Y)
    kw = {'n_boundaries': 2, 'n_spots': 5, 'dropout_probability': 0.2}
    a = [imager(11, **kw).render(h, TIP).image for _ in range(1)]
    im1, im2 = imager(11, **kw), imager(11, **kw)
    for _ in range(5):
        np.testing.assert_array_equal(im1.render(h, TIP).image, im2.render(h, TIP).image)
    assert not np.array_equal(a[0], imager(12, **kw).render(h, TIP).image)


def test_needle_brighter_than_background_with_tail_and_shadow() -> None:
    im = imager(2)
    h = straight(X, Y)
    stack = np.stack([im.render(h, TIP).image.astype(float) for _ in range(20)])
    mean = stack.mean(axis=0)
    r, c = round(127.5 - 20.0), round(127.5 + 8.0)
    needle = mean[r - 1 : r + 2, c - 2 : c + 3].mean()
    background = mean[:, :60].mean()
    assert needle > background + 60.0
    tail = mean[r + 8 : r + 10, c - 1 : c + 2].mean()  # first comet-tail echo, 1.3 mm below
    assert tail > background + 20.0
    shadow = mean[r + 60 : r + 100, c - 1 : c + 2].mean()
    assert shadow < background - 10.0


def test_dropout_frames_are_noise_only() -> None:
    im = imager(4, dropout_probability=0.5)
    h = straight(X, Y)
    frames = [im.render(h, TIP) for _ in range(60)]
    dropped = [f for f in frames if f.dropped]
    assert 15 <= len(dropped) <= 45
    normal = [f for f in frames if not f.dropped]
    for f in dropped:
        assert f.truth_rc is not None and not f.needle_visible  # truth kept for scoring
        assert f.image.mean() < 0.5 * normal[0].image.mean()
        r, c = (round(v) for v in f.truth_rc)
        assert f.image[r - 1 : r + 2, c - 2 : c + 3].mean() < 100


def test_distractors_present_when_enabled() -> None:
    h = straight(X, Y)
    base = imager(6).render(h, TIP, probe_depth_m=0.01)
    kw = {
        'n_boundaries': 3,
        'n_spots': 6,
        'distractor_depth_m': 0.02,
        'spot_length_m': (0.05, 0.06),
    }
    fr = imager(6, **kw).render(h, TIP, probe_depth_m=0.01)
    assert fr.spots_rc.shape == (6, 2)
    bright_base = int(np.count_nonzero(base.image > 200))
    bright = int(np.count_nonzero(fr.image > 200))
    assert bright > bright_base + 6 * 20
    for r, c in fr.spots_rc:
        r, c = round(r), round(c)
        assert fr.image[r - 1 : r + 2, c - 1 : c + 2].mean() > 170
    # A new insertion redraws the layout.
    im = imager(6, **kw)
    first = im.render(h, TIP, probe_depth_m=0.01).spots_rc
    im.new_insertion()
    assert not np.allclose(first, im.render(h, TIP, probe_depth_m=0.01).spots_rc)


def test_spots_come_and_go_with_depth() -> None:
    im = imager(7, n_spots=10, distractor_depth_m=0.05, spot_length_m=(3e-3, 5e-3))
    h = straight(X, Y)
    counts = {
        im.render(h, TIP, probe_depth_m=z).spots_rc.shape[0] for z in np.linspace(0, 0.05, 30)
    }
    assert len(counts) > 1


def test_speckle_off_is_smooth() -> None:
    im = imager(8, speckle=False, tissue_variation_db=0.0)
    img = im.render(straight(X, Y), TIP, probe_depth_m=0.06).image.astype(float)
    assert img[:, :100].std(axis=1).max() < 1.0
    spk = imager(8).render(straight(X, Y), TIP, probe_depth_m=0.06).image.astype(float)
    assert spk[:, :100].std() > 10.0


@pytest.mark.parametrize(
    ('kwargs', 'match'),
    [
        ({'needle_diameter_m': 0.0}, 'needle_diameter_m'),
        ({'dropout_probability': 1.0}, 'dropout_probability'),
        ({'reverb_decay': 1.5}, 'reverb_decay'),
        ({'n_spots': -1}, 'n_spots'),
        ({'spot_diameter_m': (2e-3, 1e-3)}, 'spot_diameter_m'),
        ({'frame_rate_hz': float('nan')}, 'frame_rate_hz'),
    ],
)
def test_bad_params(kwargs: dict, match: str) -> None:
    with pytest.raises(ImagingError, match=match):
        ImagerParams(**kwargs)


def test_bad_render_inputs() -> None:
    im = imager()
    with pytest.raises(ImagingError, match='tip_p'):
        im.render(straight(X, Y), np.array([0.0, np.nan, 0.01]))
    with pytest.raises(ImagingError, match='probe_depth_m'):
        im.render(straight(X, Y), TIP, probe_depth_m=float('nan'))
    with pytest.raises(ImagingError, match='rng'):
        UltrasoundImager(rng=0)  # type: ignore[arg-type]
    assert ImagerParams().frame_period_s == pytest.approx(0.05)


def test_frames_of_a_plant_insertion_lag_the_tip() -> None:
    from needle_plant.plant import NeedlePlant
    from needle_plant.tissue import Tissue

    plant = NeedlePlant(Tissue('rucker_liver'), p0=[X, Y, 0.0])
    im = imager(9)
    g = im.geometry
    rows = []
    for _ in range(150):  # 15 mm at 2 mm/s, one frame per 0.05 s
        plant.step(0.05, insertion_velocity_mps=0.002, rotation_position_rad=0.0)
        fr = im.render(plant.history, plant.p)
        if fr.truth_rc is None:
            assert plant.p[2] < im.params.probe_lag_m + 1e-3  # not yet past the lag
            continue
        cross = plant.history.crossing_depth(plant.p[2] - 2e-3)
        assert fr.truth_rc == pytest.approx(g.tissue_to_pixel(cross[0], cross[1]), abs=1e-9)
        rows.append(fr.truth_rc[0])
    assert len(rows) > 100
    # The needle bends toward -y: the imaged cross-section climbs up the image.
    assert rows[-1] < rows[0] - 1.0
