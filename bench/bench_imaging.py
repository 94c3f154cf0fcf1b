"""Cost of one simulated B-mode frame (256 x 256 by default): prints ms/frame.

Budget (issue 5): at most 3 ms per 256 x 256 frame on the 2-core machine.
"""

from __future__ import annotations

import timeit

import numpy as np

from needle_plant.history import ShaftHistory
from needle_tracker.geometry import ImageGeometry
from needle_tracker.imaging import ImagerParams, UltrasoundImager


def straight_history(x_m: float, y_m: float, depth_m: float = 0.06) -> ShaftHistory:
    """A straight shaft along z at (x_m, y_m), one record per 0.1 mm."""
    h = ShaftHistory()
    z = np.linspace(0.0, depth_m, int(depth_m / 1e-4) + 1)
    n = z.size
    p = np.stack([np.full(n, x_m), np.full(n, y_m), z], axis=1)
    h.extend(z.copy(), z / 2e-3, p, np.broadcast_to(np.eye(3), (n, 3, 3)).copy())
    return h


def ms_per_frame(params: ImagerParams, geometry: ImageGeometry, number: int = 200) -> float:
    imager = UltrasoundImager(geometry, params, rng=np.random.default_rng(0))
    history = straight_history(1e-3, 2e-3)
    tip = np.array([1e-3, 2e-3, 0.04])
    imager.render(history, tip)
    times = timeit.repeat(lambda: imager.render(history, tip), number=number, repeat=7)
    return float(np.median(times) / number * 1e3)


def main() -> None:
    g = ImageGeometry()
    cases = [
        ('default (needle, speckle, tail, shadow)', ImagerParams(), g),
        (
            'with 3 boundaries + 8 spots in view',
            ImagerParams(
                n_boundaries=3, n_spots=8, distractor_depth_m=0.04, spot_length_m=(0.08, 0.1)
            ),
            g,
        ),
        ('512 x 512 at 0.075 mm', ImagerParams(), ImageGeometry(512, 512, 0.075e-3)),
    ]
    for name, params, geom in cases:
        print(f'{name:42s} {ms_per_frame(params, geom):7.3f} ms/frame  (budget 3 ms at 256 x 256)')


if __name__ == '__main__':
    main()
