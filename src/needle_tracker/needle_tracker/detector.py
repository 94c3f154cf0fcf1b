"""Needle cross-section detector for transverse B-mode ultrasound frames.

:func:`detect_needle` finds the centre of the needle's cross-section in a mono8 image whose rows
run along the beam (row 0 at the probe) and whose columns are lateral. The needle shows as a
bright, gauge-sized echo, usually followed further down the beam by a reverberation ("comet")
tail inside an acoustic shadow. The detector:

1. smooths speckle with a Gaussian of about a fifth of the needle diameter;
2. removes the background and laterally extended echoes (tissue boundaries) with a white
   top-hat whose structuring element is a horizontal line three needle diameters long, so
   blobs and vertical streaks survive and horizontal bands do not;
3. thresholds that contrast map at a multiple of its robust noise scale (median and 84th
   percentile), so no absolute grey level of any one scanner or simulator is assumed;
4. takes the local maxima of that map (one per needle-sized neighbourhood) and, from each,
   climbs the column to the *uppermost* echo of its vertical streak (the needle, not its
   reverberation tail below), scored by contrast, lateral width against the needle diameter
   and the brightness of the band below it over its flanks (a comet tail fills it; a
   calcification's shadow darkens it);
5. drops candidates that sit in the tail of another one, gates on the filter's prediction
   and returns the best candidate above ``min_score``, centred with sub-pixel accuracy by a
   mean-shift centroid on linear amplitude (log compression undone with ``dynamic_range_db``),
   or None.

All scale parameters are in pixels and follow the needle diameter in pixels; contrast is in
units of the image's own noise scale. Coordinates are (row, col) in pixels with pixel centres
at integer values, the convention of the image generator's ``truth_rc``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_tracker.errors import DetectorInputError

__all__ = ['DEFAULT_NEEDLE_DIAMETER_PX', 'Detection', 'as_mono8', 'detect_needle']

# 18 G needle (1.27 mm outer diameter) at the default 0.15 mm pixel spacing.
DEFAULT_NEEDLE_DIAMETER_PX = 1.27e-3 / 0.15e-3

# Smallest image side accepted [px]; anything smaller holds no needle with context around it.
_MIN_SIDE_PX = 8
# Contrast (in noise-scale units above the threshold) at which the contrast term saturates.
_CONTRAST_FULL = 6.0
# Tail contrast over the flanks [speckle std units]: no credit below _TAIL_MIN, full at _TAIL_FULL.
_TAIL_MIN = 2.0
_TAIL_FULL = 3.5
# Local maxima examined per frame, brightest first.
_MAX_PEAKS = 16
# Share of the peak contrast above which pixels weigh in the sub-pixel centroid.
_CORE = 0.7
# Apparent echo width at half maximum over the needle diameter: log compression widens it.
_WIDTH_RATIO = 1.3
# Spread of the log width ratio accepted by the size term (0.5x or 2x the expected width -> 0.2).
_SIZE_LOG_SIGMA = 0.4
# Grey levels below which a frame is treated as featureless (constant or nearly so).
_MIN_DYNAMIC_RANGE = 2.0


@dataclass(frozen=True)
class Detection:
    """One needle detection.

    Attributes:
        row: Sub-pixel row of the cross-section centre [px] (along the beam, 0 at the probe).
        col: Sub-pixel column of the cross-section centre [px] (lateral).
        score: Confidence in [0, 1]: contrast x size x lateral shape x tail evidence.
        area_px: Pixels of the echo above 70 % of its peak linear amplitude (centroid support).
        contrast: Peak contrast of the blob over the local background [noise-scale units].
        tail: Mean brightness of the band below the echo over its lateral flanks [speckle std].
        n_candidates: Candidate blobs examined in the search window (1 = unambiguous).
    """

    row: float
    col: float
    score: float
    area_px: int
    contrast: float = 0.0
    tail: float = 0.0
    n_candidates: int = 1

    @property
    def rc(self) -> NDArray[np.float64]:
        """(row, col) as an array, shape (2,) [px]."""
        return np.array([self.row, self.col])


def as_mono8(image: ArrayLike) -> NDArray[np.uint8]:
    """Check an image and return it as a contiguous uint8 (H, W) array.

    Accepts uint8 as is; float images with values in [0, 1] are scaled by 255 and float images in
    [0, 255] are rounded. Everything else raises, naming what was wrong.

    Raises:
        DetectorInputError: Not an array, wrong dtype, ndim other than 2, a side smaller than
            8 px, or non-finite / out-of-range float values.
    """
    if not isinstance(image, np.ndarray):
        raise DetectorInputError(f'image must be a numpy array, got {type(image).__name__}')
    if image.ndim != 2:
        hint = ' (convert colour frames with cv2.cvtColor first)' if image.ndim == 3 else ''
        raise DetectorInputError(f'image must be 2-D (H, W), got shape {image.shape}{hint}')
    if image.size == 0 or min(image.shape) < _MIN_SIDE_PX:
        raise DetectorInputError(
            f'image must be at least {_MIN_SIDE_PX} x {_MIN_SIDE_PX} px, got shape {image.shape}'
        )
    if image.dtype == np.uint8:
        return np.ascontiguousarray(image)
    if image.dtype.kind == 'f':
        if not np.all(np.isfinite(image)):
            raise DetectorInputError('image has non-finite values (NaN or inf)')
        lo, hi = float(image.min()), float(image.max())
        if lo < 0.0 or hi > 255.0:
            raise DetectorInputError(
                f'float image values must lie in [0, 1] or [0, 255], got [{lo:g}, {hi:g}]'
            )
        scale = 255.0 if hi <= 1.0 else 1.0
        return np.ascontiguousarray(np.rint(image * scale).astype(np.uint8))
    raise DetectorInputError(
        f'image dtype must be uint8 (or float in [0, 1] / [0, 255]), got {image.dtype}'
    )


def _check_prior(prior_rc: ArrayLike | None) -> tuple[float, float] | None:
    if prior_rc is None:
        return None
    try:
        arr = np.asarray(prior_rc, dtype=float)
    except (TypeError, ValueError) as err:
        raise DetectorInputError(f'prior_rc must be (row, col) numbers, got {prior_rc!r}') from err
    if arr.shape != (2,):
        raise DetectorInputError(f'prior_rc must have shape (2,), got shape {arr.shape}')
    if not np.all(np.isfinite(arr)):
        raise DetectorInputError(f'prior_rc must be finite, got {arr.tolist()}')
    return float(arr[0]), float(arr[1])


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise DetectorInputError(f'{name} must be finite and > 0, got {value}')
    return value


@dataclass(frozen=True)
class _Candidate:
    row: float
    col: float
    top: int
    bottom: int
    score: float
    area_px: int
    contrast: float
    tail: float


def detect_needle(
    image: ArrayLike,
    prior_rc: ArrayLike | None = None,
    *,
    gate_radius_px: float | None = None,
    min_score: float = 0.4,
    needle_diameter_px: float | None = None,
    threshold_sigma: float = 3.0,
    tail_weight: float = 0.8,
    dynamic_range_db: float = 60.0,
) -> Detection | None:
    """Find the needle cross-section centre in a transverse B-mode frame.

    Args:
        image: mono8 frame, shape (H, W), rows along the beam (row 0 at the probe). Float frames
            in [0, 1] or [0, 255] are converted (see :func:`as_mono8`).
        prior_rc: Predicted (row, col) [px] from the tracking filter, shape (2,), or None to
            search the whole frame. With a prior only candidates within ``gate_radius_px`` of it
            are accepted, and the search is restricted to a window around it.
        gate_radius_px: Gating distance around ``prior_rc`` [px]; default 4 needle diameters.
            Ignored without a prior.
        min_score: Smallest score in [0, 1] accepted as a detection; lower -> None.
        needle_diameter_px: Apparent needle diameter [px]; default
            :data:`DEFAULT_NEEDLE_DIAMETER_PX` (18 G at 0.15 mm/px). Sets every length scale.
        threshold_sigma: Candidate threshold on the contrast map [noise-scale units].
        tail_weight: Share of the score in [0, 1] that needs a bright tail below the echo;
            0 ignores tails, 1 accepts only echoes with a tail.
        dynamic_range_db: Log-compression range of the frame [dB] (grey 0..255 spans it);
            used to undo the compression for the sub-pixel centroid. 50-70 dB is typical.

    Returns:
        The best :class:`Detection`, or None when nothing needle-like is there (featureless
        frame, no candidate above ``min_score``, or the prior's gate lies outside the frame).

    Raises:
        DetectorInputError: Bad image (dtype, shape, non-finite), non-finite or misshapen prior,
            or non-positive scale parameters.
    """
    img = as_mono8(image)
    prior = _check_prior(prior_rc)
    d = _positive(
        'needle_diameter_px',
        DEFAULT_NEEDLE_DIAMETER_PX if needle_diameter_px is None else needle_diameter_px,
    )
    k = _positive('threshold_sigma', threshold_sigma)
    if not 0.0 <= tail_weight <= 1.0:
        raise DetectorInputError(f'tail_weight must be in [0, 1], got {tail_weight}')
    dr_db = _positive('dynamic_range_db', dynamic_range_db)
    H, W = img.shape
    r0 = c0 = 0
    gate = math.inf
    if prior is not None:
        gate = _positive('gate_radius_px', 4.0 * d if gate_radius_px is None else gate_radius_px)
        pr, pc = prior
        # Nothing of the gate disc lies in the frame: nothing to find.
        if pr < -gate or pr > H - 1 + gate or pc < -gate or pc > W - 1 + gate:
            return None
        # Window: the gate plus room for the background line (lateral) and the tail (below).
        r0 = max(0, math.floor(pr - gate - 2.0 * d))
        r1 = min(H, math.ceil(pr + gate + 5.0 * d) + 1)
        c0 = max(0, math.floor(pc - gate - 3.0 * d))
        c1 = min(W, math.ceil(pc + gate + 3.0 * d) + 1)
        if r1 - r0 < _MIN_SIDE_PX or c1 - c0 < _MIN_SIDE_PX:
            return None
        img = img[r0:r1, c0:c1]
    cands = _candidates(img, d, k, tail_weight, dr_db, min_score)
    if not cands:
        return None
    best: _Candidate | None = None
    best_rank = -1.0
    for c in cands:
        if c.score < min_score:
            continue
        # Saturated scores tie: the stronger tail (the needle's comet) breaks the tie.
        rank = c.score * (1.0 + 0.02 * min(max(c.tail, 0.0), 20.0))
        if prior is not None:
            dist = math.hypot(c.row + r0 - prior[0], c.col + c0 - prior[1])
            if dist > gate:
                continue
            # Among plausible echoes prefer the one nearer the prediction.
            rank *= math.exp(-0.5 * (dist / gate) ** 2)
        if rank > best_rank:
            best, best_rank = c, rank
    if best is None:
        return None
    return Detection(
        row=best.row + r0,
        col=best.col + c0,
        score=best.score,
        area_px=best.area_px,
        contrast=best.contrast,
        tail=best.tail,
        n_candidates=len(cands),
    )


@functools.lru_cache(maxsize=8)
def _linear_lut(dynamic_range_db: float) -> NDArray[np.float32]:
    """Grey level 0..255 -> linear echo amplitude (1 at 255) for a log-compressed image."""
    g = np.arange(256, dtype=np.float64)
    return (10.0 ** ((g / 255.0 - 1.0) * dynamic_range_db / 20.0)).astype(np.float32)


def _percentiles_u8(img: NDArray[np.uint8], fractions: tuple[float, ...]) -> list[float]:
    """Grey levels at the given cumulative fractions, from the 256-bin histogram (fast)."""
    hist = cv2.calcHist([img], [0], None, [256], [0, 256]).ravel()
    cdf = np.cumsum(hist) / max(float(hist.sum()), 1.0)
    return [float(np.searchsorted(cdf, f)) for f in fractions]


def _odd(n: float) -> int:
    m = max(3, round(n))
    return m if m % 2 else m + 1


def _candidates(
    img: NDArray[np.uint8],
    d: float,
    k: float,
    tail_weight: float,
    dynamic_range_db: float,
    min_score: float = 0.0,
) -> list[_Candidate]:
    """Scored needle candidates in ``img``, with tail pieces of another candidate removed."""
    if float(img.max()) - float(img.min()) < _MIN_DYNAMIC_RANGE:
        return []
    sigma = max(0.8, d / 5.0)
    smooth = cv2.GaussianBlur(img, (0, 0), sigmaX=sigma, sigmaY=sigma)
    line = cv2.getStructuringElement(cv2.MORPH_RECT, (_odd(3.0 * d), 1))
    tophat = cv2.morphologyEx(smooth, cv2.MORPH_TOPHAT, line)
    q50, q84 = _percentiles_u8(tophat, (0.50, 0.84))
    noise = max(float(q84 - q50), 1.0)
    s16, s84 = _percentiles_u8(smooth, (0.16, 0.84))
    speckle = max(0.5 * float(s84 - s16), 1.0)
    # Local maxima of the contrast map, one per needle-sized neighbourhood, above threshold.
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (_odd(0.8 * d), _odd(0.8 * d)))
    # A peak below k + _CONTRAST_FULL * min_score cannot reach min_score: skip it early.
    level = float(q50) + (k + _CONTRAST_FULL * max(min_score, 0.0)) * noise
    peaks = (tophat >= cv2.dilate(tophat, disc)) & (tophat > level)
    pr, pc = np.nonzero(peaks)
    if pr.size == 0:
        return []
    th = tophat.astype(np.float32) - np.float32(q50)
    lut = _linear_lut(dynamic_range_db)
    # Light axial smoothing for the centroid, so the tail below does not bleed into the echo.
    fine = cv2.GaussianBlur(img, (0, 0), sigmaX=sigma, sigmaY=min(sigma, 0.7))
    sm = smooth.astype(np.float32)
    order = np.argsort(th[pr, pc])[::-1]
    taken: list[tuple[int, int]] = []
    out: list[_Candidate] = []
    for idx in order[:_MAX_PEAKS]:
        r, c = int(pr[idx]), int(pc[idx])
        # Plateaus give several equal maxima: keep one per half diameter.
        if any((r - a) ** 2 + (c - b) ** 2 < 0.25 * d * d for a, b in taken):
            continue
        taken.append((r, c))
        cand = _analyse(th, sm, fine, lut, r, c, d, noise, speckle, k, tail_weight)
        if cand is not None:
            out.append(cand)
    return _drop_tail_pieces(_unique(out, d), d)


def _unique(cands: list[_Candidate], d: float) -> list[_Candidate]:
    """One candidate per echo: peaks that converged to the same centre collapse to the best."""
    out: list[_Candidate] = []
    for c in sorted(cands, key=lambda c: -c.score):
        if all((c.row - o.row) ** 2 + (c.col - o.col) ** 2 > 0.25 * d * d for o in out):
            out.append(c)
    return out


def _analyse(
    th: NDArray[np.float32],
    sm: NDArray[np.float32],
    sm8: NDArray[np.uint8],
    lut: NDArray[np.float32],
    r: int,
    c: int,
    d: float,
    noise: float,
    speckle: float,
    k: float,
    tail_weight: float,
) -> _Candidate | None:
    """Score the echo peaking at (r, c) of the contrast map ``th`` (background 0)."""
    H, W = th.shape
    lim = math.ceil(2.0 * d)
    # Uppermost echo of the streak: climb the column profile to the top of the bright run
    # above the peak, then take the first local maximum from there down.
    hb = max(1, round(0.25 * d))
    ca, cb = max(0, c - hb), min(W, c + hb + 1)
    ra = max(0, r - 8 * lim)
    prof = th[ra : r + 1, ca:cb].mean(axis=1)
    i = prof.size - 1
    half = 0.5 * float(prof[i])
    while i > 0 and prof[i - 1] >= half:
        i -= 1
    while i < prof.size - 1 and prof[i + 1] >= prof[i]:
        i += 1
    if i < prof.size - 1:
        r = ra + i
        c = ca + int(np.argmax(th[r, ca:cb]))
    peak = float(th[r, c])
    half = 0.5 * peak
    # Extent at half maximum: lateral along row r, upward along column c (the tail lies below).
    left = c
    while left > 0 and c - left < lim and th[r, left - 1] >= half:
        left -= 1
    right = c
    while right < W - 1 and right - c < lim and th[r, right + 1] >= half:
        right += 1
    width = right - left + 1
    up = r
    while up > 0 and r - up < lim and th[up - 1, c] >= half:
        up -= 1
    hu = max(1, r - up)
    # Mean shift on linear amplitude (log compression undone, which would widen the echo
    # unevenly: the tail below is brighter than the tissue above): centroid of the amplitude
    # above _CORE of the echo's peak, in a window symmetric about the current centre.
    hw = max(1, math.ceil(0.5 * width))
    rc, cc = float(r), float(c)
    blob = np.zeros((1, 1), np.float32)
    for _ in range(3):
        ri, ci = round(rc), round(cc)
        ra, rb = max(0, ri - hu), min(H, ri + hu + 1)
        ca, cb = max(0, ci - hw), min(W, ci + hw + 1)
        amp = lut[sm8[ra:rb, ca:cb]]
        blob = amp - np.float32(_CORE * float(amp.max()))
        np.maximum(blob, 0.0, out=blob)
        wsum = float(blob.sum())
        if wsum <= 0.0:
            return None
        rc = float(blob.sum(axis=1) @ np.arange(ra, rb, dtype=np.float64)) / wsum
        cc = float(blob.sum(axis=0) @ np.arange(ca, cb, dtype=np.float64)) / wsum
    area = int(np.count_nonzero(blob))
    contrast = peak / noise
    c_term = min(1.0, max(0.0, (contrast - k) / _CONTRAST_FULL))
    s_term = math.exp(-0.5 * (math.log(width / (_WIDTH_RATIO * d)) / _SIZE_LOG_SIGMA) ** 2)
    # Laterally extended echoes (boundaries that survived the top-hat) are not needles.
    e_term = min(1.0, max(0.0, (4.0 - width / d) / 1.5))
    # The band starts below the echo's own lower flank (log compression makes it linger).
    tail = _tail_contrast(sm, rc, cc, round(rc + hu + 0.4 * d), d, speckle)
    t_term = min(1.0, max(0.0, (tail - _TAIL_MIN) / (_TAIL_FULL - _TAIL_MIN)))
    score = c_term * s_term * e_term * ((1.0 - tail_weight) + tail_weight * t_term)
    return _Candidate(
        row=rc,
        col=cc,
        top=round(rc) - hu,
        bottom=round(rc) + hu,
        score=score,
        area_px=area,
        contrast=contrast,
        tail=tail,
    )


def _tail_contrast(
    sm: NDArray[np.float32], row: float, col: float, bottom: int, d: float, noise: float
) -> float:
    """Mean brightness of the band below the echo (4 diameters long) over its lateral flanks.

    Reverberation echoes fill the band while the flanks keep tissue speckle; a calcification's
    shadow makes the band darker instead. In noise-scale units; 0 when the
    band or both flanks fall outside the image.
    """
    H, W = sm.shape
    ra = bottom + 1
    rb = min(H, round(bottom + 4.0 * d) + 1)
    if rb - ra < 3:
        return 0.0
    hw = max(1, round(0.4 * d))
    ci = round(col)
    ba, bb = max(0, ci - hw), min(W, ci + hw + 1)
    if bb <= ba:
        return 0.0
    band = sm[ra:rb, ba:bb].mean(axis=1)
    fa, fb = round(1.5 * d), round(2.5 * d)
    flanks = []
    if ci - fa > 0:
        flanks.append(sm[ra:rb, max(0, ci - fb) : ci - fa].mean(axis=1))
    if ci + fa + 1 < W:
        flanks.append(sm[ra:rb, ci + fa + 1 : min(W, ci + fb + 1)].mean(axis=1))
    if not flanks:
        return 0.0
    diff = band - np.mean(flanks, axis=0)
    # Mean over the whole band: a comet tail fills it, while one echo that happens to lie below
    # (another spot, a boundary) covers only a few of its rows.
    return float(diff.mean()) / noise


def _drop_tail_pieces(cands: list[_Candidate], d: float) -> list[_Candidate]:
    """Remove candidates lying in the streak below another candidate (its reverberation tail)."""
    if len(cands) < 2:
        return cands
    keep = []
    for b in cands:
        in_tail = any(
            a is not b
            and a.bottom < b.top
            and b.top - a.bottom <= 6.0 * d
            and abs(a.col - b.col) <= 0.8 * d
            and a.contrast >= 0.6 * b.contrast
            for a in cands
        )
        if not in_tail:
            keep.append(b)
    return keep
