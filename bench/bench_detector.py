"""Needle detector: ms per 256 x 256 frame (with and without a prior) and accuracy figures.

Frames come from the project's ``UltrasoundImager`` on straight seeded insertions (random entry
offset and slope). Prints ms/frame (best of 5 repeats), detection rate, detection error RMS in mm
and false detections on frames without a needle (plane beyond the tip), at default settings and
with distractors (tissue boundaries, calcification-like spots).
"""

from __future__ import annotations

import time

import numpy as np

from needle_plant.history import ShaftHistory
from needle_tracker.detector import detect_needle
from needle_tracker.geometry import ImageGeometry
from needle_tracker.imaging import Frame, ImagerParams, UltrasoundImager


def line_history(x0: float, y0: float, sx: float, sy: float, n: int = 101) -> ShaftHistory:
    """Straight shaft from (x0, y0, 0) [m] with slopes (sx, sy) [m/m], 0.1 m long."""
    h = ShaftHistory()
    z = np.linspace(0.0, 0.1, n)
    p = np.stack([x0 + sx * z, y0 + sy * z, z], axis=1)
    h.extend(z * np.sqrt(1 + sx**2 + sy**2), z, p, np.broadcast_to(np.eye(3), (n, 3, 3)))
    return h


def frames(
    seed: int, n_ins: int, per: int, *, beyond_tip: bool = False, **params: object
) -> list[Frame]:
    """Frames along n_ins insertions; beyond_tip puts the plane 2 mm past the tip (no needle)."""
    rng = np.random.default_rng(seed)
    im = UltrasoundImager(ImageGeometry(), ImagerParams(**params), rng=rng)
    out = []
    for i in range(n_ins):
        if i:
            im.new_insertion()
        h = line_history(
            rng.uniform(-0.012, 0.012),
            rng.uniform(-0.01, 0.012),
            rng.uniform(-0.05, 0.05),
            rng.uniform(-0.05, 0.05),
        )
        for z in np.linspace(0.01, 0.07, per):
            tip_z = z - 2e-3 if beyond_tip else z + 2e-3
            out.append(im.render(h, np.array([0.0, 0.0, tip_z]), probe_depth_m=z))
    return out


def ms_per_frame(fs: list[Frame], *, prior: bool, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for f in fs:
            detect_needle(f.image, f.truth_rc if prior else None)
        times.append((time.perf_counter() - t0) / len(fs))
    # Best of the repeats: the machine is shared, the minimum is the cost of the code itself.
    return float(np.min(times) * 1e3)


def accuracy(fs: list[Frame], *, prior: bool) -> tuple[float, float, int]:
    """(detection rate, RMS error [m] of detections within 5 px, detections further away)."""
    px = ImageGeometry().pixel_spacing_m
    errs, found, wrong = [], 0, 0
    for f in fs:
        det = detect_needle(f.image, f.truth_rc if prior else None)
        if det is None:
            continue
        found += 1
        e = float(np.hypot(det.row - f.truth_rc[0], det.col - f.truth_rc[1]))
        if e > 5.0:
            wrong += 1
        else:
            errs.append(e)
    rms = float(np.sqrt(np.mean(np.square(errs)))) * px if errs else float('nan')
    return found / len(fs), rms, wrong


def main() -> None:
    cases = {
        'default': {},
        'no speckle': {'speckle': False},
        'distractors (3 boundaries, 30 spots)': {'n_boundaries': 3, 'n_spots': 30},
    }
    print('needle detector, 256 x 256 frames, 0.15 mm/px, 18 G needle')
    for name, params in cases.items():
        fs = [f for f in frames(11, 10, 20, **params) if f.needle_visible]
        t_free, t_prior = ms_per_frame(fs, prior=False), ms_per_frame(fs, prior=True)
        print(f'{name}: {len(fs)} frames')
        print(f'  time: {t_free:.3f} ms/frame without prior, {t_prior:.3f} ms/frame with prior')
        for prior in (False, True):
            rate, rms, wrong = accuracy(fs, prior=prior)
            label = 'with prior (gate 4 d)' if prior else 'no prior'
            print(
                f'  {label:22s} detection rate {rate * 100:5.1f} %, RMS {rms * 1e3:.3f} mm, '
                f'{wrong} wrong (> 5 px)'
            )
    for name, params in (('no needle', {}), ('no needle, distractors', cases[list(cases)[2]])):
        fs = frames(12, 10, 20, beyond_tip=True, **params)
        false = sum(detect_needle(f.image) is not None for f in fs)
        print(f'{name}: {false} false detections in {len(fs)} frames')


if __name__ == '__main__':
    main()
