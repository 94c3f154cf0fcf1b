"""Transverse B-mode ultrasound frames of the needle cross-section (seeded, fast).

The probe plane is perpendicular to the insertion axis z and follows the tip
with a lag (``probe_lag_m``), so the imaged point is where the *shaft* crosses
the plane (``ShaftHistory.crossing_depth``), as in Fallahi's set-up (§4.2).

Image formation works in decibels relative to full scale, so products become
sums and the expensive parts are precomputed once:

* tissue echogenicity map (smooth, seeded) + hyperechoic boundary lines +
  depth gain (round-trip attenuation minus time-gain compensation), in dB;
* a fully developed speckle texture: complex Gaussian scatterers blurred by
  the axial/lateral PSF, magnitude (Rayleigh amplitude), in dB, twice the
  image size; each frame takes a crop at a random offset (decorrelated speckle);
* per frame only small patches are computed in linear amplitude: the needle's
  PSF-blurred ellipse, its reverberation (comet) tail below it along the beam,
  and the acoustic shadow (a dB drop below the needle); the same for
  calcification-like spots near the plane.

Log compression maps [-dynamic_range_db, 0] dB to grey 0..255 (mono8).

Units: metres, seconds, dB. Randomness only from the Generator passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_plant.history import ShaftHistory
from needle_tracker.errors import ImagingError
from needle_tracker.geometry import ImageGeometry

__all__ = ['Frame', 'ImagerParams', 'UltrasoundImager']


@dataclass(frozen=True)
class ImagerParams:
    """Appearance and timing of the simulated B-mode frames.

    Amplitudes are dB relative to full scale (0 dB = white after log
    compression, -dynamic_range_db = black).

    Attributes:
        needle_diameter_m: outer diameter [m]; 18 G = 1.27 mm.
        needle_axial_ratio: axial / lateral size of the needle ellipse (the
            echo is flattened along the beam: mostly the top surface echoes).
        needle_echo_db: needle echo peak [dB].
        needle_echo_jitter_db: frame-to-frame std of the needle echo [dB]
            (specular reflection varies with the incidence angle).
        needle_speckle_fraction: share of the speckle modulation on the needle
            echo, 0 (clean specular) .. 1 (fully speckled).
        probe_lag_m: the plane sits this far behind the tip along z [m].
        frame_rate_hz: frame rate [Hz] (Fallahi: 20 Hz, every 0.05 s).
        tissue_db: mean tissue echo [dB].
        tissue_variation_db: std of the smooth tissue echogenicity variation [dB].
        speckle: multiplicative Rayleigh speckle on or off.
        speckle_strength: 1 = fully developed speckle (5.6 dB std), 0 = none.
        psf_axial_sigma_m, psf_lateral_sigma_m: Gaussian PSF sigmas [m].
        attenuation_db_per_m: round-trip attenuation [dB/m].
        tgc_db_per_m: time-gain compensation slope [dB/m] (undoes attenuation).
        dynamic_range_db: log compression range [dB].
        reverb_count: number of comet-tail echoes below the needle.
        reverb_spacing_m: axial spacing of the tail echoes [m].
        reverb_decay: amplitude ratio between successive tail echoes (0..1).
        shadow_strength: fraction of the echo removed below the needle (0..1).
        n_boundaries: hyperechoic tissue-boundary lines per insertion.
        boundary_db: boundary line brightness above the tissue [dB].
        n_spots: calcification-like bright spots per insertion.
        spot_diameter_m: (min, max) spot diameters [m].
        spot_db: spot echo peak [dB].
        spot_length_m: (min, max) extent of a spot along z [m]: it shows only
            while the plane is within it.
        distractor_depth_m: spots are placed along z in [0, this] [m].
        dropout_probability: probability that a frame is lost (noise only).
        noise_db: level of the noise-only dropout frames [dB].
    """

    needle_diameter_m: float = 1.27e-3
    needle_axial_ratio: float = 0.7
    needle_echo_db: float = -3.0
    needle_echo_jitter_db: float = 1.5
    needle_speckle_fraction: float = 0.5
    probe_lag_m: float = 2e-3
    frame_rate_hz: float = 20.0
    tissue_db: float = -38.0
    tissue_variation_db: float = 2.0
    speckle: bool = True
    speckle_strength: float = 1.0
    psf_axial_sigma_m: float = 0.15e-3
    psf_lateral_sigma_m: float = 0.3e-3
    attenuation_db_per_m: float = 300.0
    tgc_db_per_m: float = 250.0
    dynamic_range_db: float = 60.0
    reverb_count: int = 5
    reverb_spacing_m: float = 1.3e-3
    reverb_decay: float = 0.5
    shadow_strength: float = 0.5
    n_boundaries: int = 0
    boundary_db: float = 18.0
    n_spots: int = 0
    spot_diameter_m: tuple[float, float] = (0.6e-3, 1.5e-3)
    spot_db: float = -8.0
    spot_length_m: tuple[float, float] = (3e-3, 12e-3)
    distractor_depth_m: float = 0.08
    dropout_probability: float = 0.0
    noise_db: float = -52.0

    def __post_init__(self) -> None:
        positive = (
            'needle_diameter_m',
            'needle_axial_ratio',
            'frame_rate_hz',
            'psf_axial_sigma_m',
            'psf_lateral_sigma_m',
            'dynamic_range_db',
            'reverb_spacing_m',
            'distractor_depth_m',
        )
        nonneg = ('needle_echo_jitter_db', 'tissue_variation_db', 'attenuation_db_per_m')
        unit = ('needle_speckle_fraction', 'speckle_strength', 'reverb_decay')
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple):
                if len(v) != 2 or not all(math.isfinite(x) and x > 0 for x in v) or v[0] > v[1]:
                    raise ImagingError(f'{f.name} must be (min, max) with 0 < min <= max, got {v}')
            elif isinstance(v, bool):
                continue
            elif not math.isfinite(v):
                raise ImagingError(f'{f.name} must be finite, got {v}')
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ImagingError(f'{name} must be > 0, got {getattr(self, name)}')
        for name in nonneg:
            if getattr(self, name) < 0.0:
                raise ImagingError(f'{name} must be >= 0, got {getattr(self, name)}')
        for name in unit:
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ImagingError(f'{name} must be in [0, 1], got {getattr(self, name)}')
        if not 0.0 <= self.shadow_strength < 1.0:
            raise ImagingError(f'shadow_strength must be in [0, 1), got {self.shadow_strength}')
        if not 0.0 <= self.dropout_probability < 1.0:
            raise ImagingError(
                f'dropout_probability must be in [0, 1), got {self.dropout_probability}'
            )
        for name in ('reverb_count', 'n_boundaries', 'n_spots'):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise ImagingError(f'{name} must be an integer >= 0, got {v}')

    @property
    def frame_period_s(self) -> float:
        """1 / frame_rate_hz [s]."""
        return 1.0 / self.frame_rate_hz


@dataclass(frozen=True)
class Frame:
    """One B-mode frame and its ground truth.

    Attributes:
        image: mono8 image, shape (H, W), rows along the beam.
        truth_rc: (row, col) [px] of the needle cross-section centre (where the
            shaft crosses the plane), or None when the plane is beyond the tip
            or the crossing is outside the field of view (nothing drawn). In a
            dropout frame it is still the true position, though not visible.
        truth_p_m: the shaft crossing point in the tissue frame [m], shape (3,), or None.
        probe_depth_m: z of the image plane [m].
        dropped: dropout frame (noise only, no needle or tissue).
        spots_rc: (row, col) [px] of the calcification-like spots drawn, shape (n, 2).
    """

    image: NDArray[np.uint8]
    truth_rc: tuple[float, float] | None
    truth_p_m: NDArray[np.float64] | None
    probe_depth_m: float
    dropped: bool = False
    spots_rc: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))

    @property
    def needle_visible(self) -> bool:
        """True when the needle is drawn in this frame."""
        return self.truth_rc is not None and not self.dropped


class UltrasoundImager:
    """Seeded generator of transverse B-mode frames of the needle.

    Args:
        geometry: the image plane mapping (also used by the tracker).
        params: appearance; defaults if None.
        rng: source of all randomness (speckle, distractor layout, dropouts).

    The distractor layout (boundary lines, spots) and the tissue texture are
    drawn at construction; :meth:`new_insertion` redraws them for the next insertion.
    """

    def __init__(
        self,
        geometry: ImageGeometry | None = None,
        params: ImagerParams | None = None,
        *,
        rng: np.random.Generator,
    ) -> None:
        if not isinstance(rng, np.random.Generator):
            raise ImagingError(f'rng must be a numpy.random.Generator, got {type(rng).__name__}')
        self.geometry = geometry if geometry is not None else ImageGeometry()
        self.params = params if params is not None else ImagerParams()
        if not isinstance(self.geometry, ImageGeometry):
            raise ImagingError(f'geometry must be an ImageGeometry, got {type(geometry).__name__}')
        if not isinstance(self.params, ImagerParams):
            raise ImagingError(f'params must be an ImagerParams, got {type(params).__name__}')
        self.rng = rng
        g, p = self.geometry, self.params
        self._g_per_db = 255.0 / p.dynamic_range_db
        self._sp = g.pixel_spacing_m
        H, W = g.shape
        # Depth gain per row [dB]: round-trip attenuation partly undone by TGC.
        depth = g.depth_of_rows_m()
        self._gain_db = (-(p.attenuation_db_per_m - p.tgc_db_per_m) * depth).astype(np.float32)
        self._speckle_g = self._make_speckle()
        self._noise_g = np.float32((p.noise_db + p.dynamic_range_db) * self._g_per_db)
        self._bg_g = np.empty((H, W), np.float32)
        self._spots = np.zeros((0, 5))  # x, y, diameter, z0, z1
        self.new_insertion()

    # ------------------------------------------------------------------ set-up

    def _make_speckle(self) -> NDArray[np.float32]:
        """Speckle texture in grey levels (dB * 255 / DR), mean-square amplitude 1, (2H, 2W)."""
        g, p = self.geometry, self.params
        H, W = g.shape
        if not p.speckle or p.speckle_strength == 0.0:
            return np.zeros((2 * H, 2 * W), np.float32)
        sr = p.psf_axial_sigma_m / self._sp
        sc = p.psf_lateral_sigma_m / self._sp
        z = self.rng.standard_normal((2, 2 * H, 2 * W)).astype(np.float32)
        re = cv2.GaussianBlur(z[0], (0, 0), sigmaX=sc, sigmaY=sr, borderType=cv2.BORDER_REFLECT_101)
        im = cv2.GaussianBlur(z[1], (0, 0), sigmaX=sc, sigmaY=sr, borderType=cv2.BORDER_REFLECT_101)
        amp2 = re * re + im * im  # |h * n|^2: Rayleigh amplitude, exponential intensity
        amp2 /= float(amp2.mean())
        db = 10.0 * np.log10(np.maximum(amp2, 1e-6))
        return (db * (p.speckle_strength * self._g_per_db)).astype(np.float32)

    def new_insertion(self) -> None:
        """Redraw the tissue texture and the distractor layout from the rng."""
        g, p = self.geometry, self.params
        H, W = g.shape
        rng = self.rng
        # Smooth tissue echogenicity: coarse random field upsampled (cubic).
        coarse = rng.standard_normal((8, 8)).astype(np.float32)
        smooth = cv2.resize(coarse, (W, H), interpolation=cv2.INTER_CUBIC)
        smooth *= p.tissue_variation_db / max(float(smooth.std()), 1e-6)
        bg_db = p.tissue_db + smooth + self._gain_db[:, None]
        # Hyperechoic boundaries: gently curved lines across the image, blurred by the PSF.
        if p.n_boundaries:
            lines = np.zeros((H, W), np.float32)
            cols = np.arange(W)
            for _ in range(int(p.n_boundaries)):
                r0 = rng.uniform(0.1 * H, 0.95 * H)
                slope = rng.uniform(-0.25, 0.25)
                bend = rng.uniform(-20.0, 20.0)
                width_px = rng.uniform(1.0, 2.5)
                rows = r0 + slope * (cols - W / 2) + bend * ((cols - W / 2) / W) ** 2 * 4
                pts = np.stack([cols, rows], axis=1).round().astype(np.int32)
                amp = 10.0 ** (rng.uniform(0.7, 1.0) * p.boundary_db / 20.0) - 1.0
                cv2.polylines(
                    lines,
                    [pts],
                    False,
                    float(amp),
                    thickness=max(1, round(width_px)),
                    lineType=cv2.LINE_AA,
                )
            sr = p.psf_axial_sigma_m / self._sp
            sc = p.psf_lateral_sigma_m / self._sp
            lines = cv2.GaussianBlur(lines, (0, 0), sigmaX=sc, sigmaY=sr)
            bg_db = bg_db + 20.0 * np.log10(1.0 + lines)
        self._bg_g[:] = (bg_db + p.dynamic_range_db) * self._g_per_db
        # Calcification-like spots: random (x, y) in the field of view, a z extent each.
        n = int(p.n_spots)
        if n:
            rc = np.stack(
                [rng.uniform(0.1 * H, 0.9 * H, n), rng.uniform(0.05 * W, 0.95 * W, n)], axis=1
            )
            x, y = g.pixel_to_tissue(rc[:, 0], rc[:, 1])
            dia = rng.uniform(*p.spot_diameter_m, n)
            length = rng.uniform(*p.spot_length_m, n)
            zc = rng.uniform(0.0, p.distractor_depth_m, n)
            self._spots = np.stack([x, y, dia, zc - length / 2, zc + length / 2], axis=1)
        else:
            self._spots = np.zeros((0, 5))

    # ------------------------------------------------------------------ geometry

    def probe_depth(self, tip_z_m: float) -> float:
        """z of the image plane [m] for a tip at depth tip_z_m [m]: the plane lags the tip."""
        return float(tip_z_m) - self.params.probe_lag_m

    # ------------------------------------------------------------------ rendering

    def _echo_patch(
        self,
        out: NDArray[np.float32],
        row: float,
        col: float,
        diameter_m: float,
        peak_db: float,
        *,
        axial_ratio: float,
        reverb_count: int,
        shadow_strength: float,
        speckle_g: NDArray[np.float32],
        speckle_fraction: float,
    ) -> None:
        """Draw one bright ellipse (plus tail and shadow) into out (grey levels, in place)."""
        p = self.params
        H, W = out.shape
        sp = self._sp
        a_c = 0.5 * diameter_m / sp  # lateral semi-axis [px]
        a_r = a_c * axial_ratio  # axial semi-axis [px]
        s_r = p.psf_axial_sigma_m / sp
        s_c = p.psf_lateral_sigma_m / sp
        half_c = a_c + 4.0 * s_c + 1.0
        tail_px = reverb_count * p.reverb_spacing_m / sp
        r_lo = max(0, math.floor(row - a_r - 4.0 * s_r - 1.0))
        r_hi = min(H, math.ceil(row + a_r + 4.0 * s_r + 1.0 + tail_px) + 1)
        c_lo = max(0, math.floor(col - half_c))
        c_hi = min(W, math.ceil(col + half_c) + 1)
        if r_lo >= r_hi or c_lo >= c_hi:
            return
        db_per_g = 1.0 / self._g_per_db
        dr_db = p.dynamic_range_db
        cc = np.arange(c_lo, c_hi, dtype=np.float32) - np.float32(col)
        # Acoustic shadow: a dB drop under the needle, laterally as wide as the echo.
        if shadow_strength > 0.0:
            s_lo = max(0, math.floor(row))
            if s_lo < H:
                lat = np.exp(-0.5 * np.maximum(np.abs(cc) - a_c, 0.0) ** 2 / s_c**2)
                rr = np.arange(s_lo, H, dtype=np.float32) - np.float32(row)
                onset = 1.0 / (1.0 + np.exp(-(rr - a_r) / max(s_r, 0.5)))
                frac = shadow_strength * onset[:, None] * lat[None, :]
                out[s_lo:H, c_lo:c_hi] += (20.0 * self._g_per_db) * np.log10(1.0 - frac)
        rr = np.arange(r_lo, r_hi, dtype=np.float32) - np.float32(row)
        # Needle ellipse blurred by the PSF: flat inside, Gaussian fall-off outside,
        # the edge distance and sigma taken along the outward direction.
        amp = np.zeros((r_hi - r_lo, c_hi - c_lo), np.float32)
        for k in range(reverb_count + 1):
            dr = rr - np.float32(k * p.reverb_spacing_m / sp)
            u = cc[None, :] / a_c
            v = dr[:, None] / a_r
            rho = np.sqrt(u * u + v * v) + 1e-6
            cu, cv = u / rho, v / rho
            dist = (rho - 1.0) * np.sqrt((a_c * cu) ** 2 + (a_r * cv) ** 2)
            sig = np.sqrt((s_c * cu) ** 2 + (s_r * cv) ** 2)
            shape = np.exp(-0.5 * (np.maximum(dist, 0.0) / sig) ** 2)
            amp += np.float32(10.0 ** (peak_db / 20.0) * p.reverb_decay**k) * shape
        if speckle_fraction > 0.0:
            amp *= 10.0 ** (speckle_g[r_lo:r_hi, c_lo:c_hi] * (speckle_fraction * db_per_g / 20.0))
        amp *= 10.0 ** (self._gain_db[r_lo:r_hi, None] / 20.0)
        patch = out[r_lo:r_hi, c_lo:c_hi]
        lin = 10.0 ** ((patch * db_per_g - dr_db) / 20.0) + amp
        patch[:] = (20.0 * np.log10(lin) + dr_db) * self._g_per_db

    def render(
        self,
        history: ShaftHistory,
        tip_p: ArrayLike,
        *,
        probe_depth_m: float | None = None,
    ) -> Frame:
        """One frame of the plane at probe_depth_m (default: :meth:`probe_depth` of the tip).

        Args:
            history: the plant's shaft history (the imaged point is its plane crossing).
            tip_p: current tip position [m], shape (3,).
            probe_depth_m: z of the image plane [m]; None follows the tip with the lag.

        Raises:
            ImagingError: tip_p not a finite (3,) vector, or a non-finite probe depth.
        """
        g, p = self.geometry, self.params
        tip = np.asarray(tip_p, dtype=float)
        if tip.shape != (3,) or not np.all(np.isfinite(tip)):
            raise ImagingError(f'tip_p must be a finite (3,) vector in m, got {tip!r}')
        z = self.probe_depth(tip[2]) if probe_depth_m is None else float(probe_depth_m)
        if not math.isfinite(z):
            raise ImagingError(f'probe_depth_m must be finite, got {z}')
        truth_p = None if z > tip[2] else history.crossing_depth(z)
        truth_rc = None
        if truth_p is not None:
            r, c = g.tissue_to_pixel(truth_p[0], truth_p[1])
            if g.contains_rc(r, c):
                truth_rc = (float(r), float(c))
            else:
                truth_p = None
        H, W = g.shape
        rng = self.rng
        oy = int(rng.integers(0, H + 1))
        ox = int(rng.integers(0, W + 1))
        speckle = self._speckle_g[oy : oy + H, ox : ox + W]
        if p.dropout_probability > 0.0 and rng.random() < p.dropout_probability:
            out = speckle + self._noise_g
            np.clip(out, 0.0, 255.0, out=out)
            return Frame(out.astype(np.uint8), truth_rc, truth_p, z, dropped=True)
        out = cv2.add(self._bg_g, speckle)
        spots_rc = self._draw_spots(out, z, speckle)
        if truth_rc is not None:
            jitter = p.needle_echo_jitter_db * float(rng.standard_normal())
            self._echo_patch(
                out,
                truth_rc[0],
                truth_rc[1],
                p.needle_diameter_m,
                p.needle_echo_db + jitter,
                axial_ratio=p.needle_axial_ratio,
                reverb_count=int(p.reverb_count),
                shadow_strength=p.shadow_strength,
                speckle_g=speckle,
                speckle_fraction=p.needle_speckle_fraction,
            )
        np.clip(out, 0.0, 255.0, out=out)
        return Frame(out.astype(np.uint8), truth_rc, truth_p, z, spots_rc=spots_rc)

    def _draw_spots(
        self, out: NDArray[np.float32], z: float, speckle: NDArray[np.float32]
    ) -> NDArray[np.float64]:
        s = self._spots
        if s.shape[0] == 0:
            return np.zeros((0, 2))
        on = (s[:, 3] <= z) & (z <= s[:, 4])
        drawn = []
        for x, y, dia, _z0, _z1 in s[on]:
            r, c = self.geometry.tissue_to_pixel(x, y)
            self._echo_patch(
                out,
                r,
                c,
                dia,
                self.params.spot_db,
                axial_ratio=0.8,
                reverb_count=0,
                shadow_strength=0.6,
                speckle_g=speckle,
                speckle_fraction=0.5,
            )
            drawn.append((r, c))
        return np.asarray(drawn, dtype=float).reshape(-1, 2)
