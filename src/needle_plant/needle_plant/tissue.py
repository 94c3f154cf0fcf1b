"""Tissue models: needle path curvature vs depth, layers, and target motion.

The unicycle model has a single tissue parameter, the curvature k of the path
the bevel tip cuts (Rucker eq. (1), Fallahi eq. (1)). A :class:`Tissue` gives k
as a function of the tip depth (the z coordinate in the tissue frame, entry
surface at z = 0), built from a :class:`TissuePreset` (the papers' values) with
optional smooth inhomogeneity and layers, plus an optional
:class:`MotionProfile` for the displacement of the target (Rucker Table III).

Units: metres, seconds, curvature in 1/m.
"""

from __future__ import annotations

import abc
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from needle_plant.errors import TissueError
from needle_plant.kinematics import finite_vector3

__all__ = [
    'BROKEN_PRESETS',
    'MOTION_NAMES',
    'PRESETS',
    'MotionProfile',
    'NoMotion',
    'RampHoldMotion',
    'RuckerDeformationCase',
    'SinusoidalMotion',
    'Tissue',
    'TissuePreset',
    'get_preset',
    'motion_profile',
    'rucker_deformation_profiles',
]


def _finite(name: str, value: float) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError) as err:
        raise TissueError(f'{name} must be a real number, got {value!r}') from err
    if not math.isfinite(value):
        raise TissueError(f'{name} must be finite, got {value}')
    return value


@dataclass(frozen=True)
class TissuePreset:
    """Curvature of the needle path in one tissue, as reported by a paper.

    Attributes:
        name: key in :data:`PRESETS`.
        curvature_per_m: nominal path curvature k [1/m].
        curvature_range_per_m: (lo, hi) band the controller must be robust to [1/m].
        youngs_modulus_pa: tissue Young's modulus [Pa], None if not reported.
        description: material and source of the numbers.
    """

    name: str
    curvature_per_m: float
    curvature_range_per_m: tuple[float, float]
    youngs_modulus_pa: float | None
    description: str

    def __post_init__(self) -> None:
        k = _finite('curvature_per_m', self.curvature_per_m)
        lo = _finite('curvature_range_per_m[0]', self.curvature_range_per_m[0])
        hi = _finite('curvature_range_per_m[1]', self.curvature_range_per_m[1])
        if k < 0:
            raise TissueError(f'curvature_per_m must be >= 0, got {k}')
        if not 0 <= lo <= k <= hi:
            raise TissueError(
                f'curvature_range_per_m must satisfy 0 <= lo <= nominal <= hi, '
                f'got ({lo}, {hi}) with nominal {k}'
            )
        if self.youngs_modulus_pa is not None:
            e = _finite('youngs_modulus_pa', self.youngs_modulus_pa)
            if e <= 0:
                raise TissueError(f'youngs_modulus_pa must be > 0, got {e}')


# Fallahi et al. report only the pooled band 0.0024 <= k <= 0.0027 1/mm for both
# plastisol phantoms (Sec. 4). A softer gel pushes back less on the bevel, so the
# lateral tissue reaction force, and with it the path curvature, is lower: the
# softer tissue 1 (25 kPa, 20 % softener) gets the lower nominal value 2.45 1/m,
# the stiffer tissue 2 (40 kPa, 10 % softener) 2.65 1/m; both keep the paper's band.
_FALLAHI_BAND = (2.4, 2.7)

PRESETS: dict[str, TissuePreset] = {
    p.name: p
    for p in (
        TissuePreset(
            name='fallahi_tissue1',
            curvature_per_m=2.45,
            curvature_range_per_m=_FALLAHI_BAND,
            youngs_modulus_pa=25e3,
            description=(
                'Plastisol, 80 % plastic / 20 % softener, E = 25 kPa (Fallahi et al., Sec. 4). '
                'Paper gives the pooled band 2.4..2.7 1/m for both phantoms; nominal 2.45 1/m '
                'chosen in the lower half because the softer gel exerts lower reaction forces.'
            ),
        ),
        TissuePreset(
            name='fallahi_tissue2',
            curvature_per_m=2.65,
            curvature_range_per_m=_FALLAHI_BAND,
            youngs_modulus_pa=40e3,
            description=(
                'Plastisol, 80 % plastic / 10 % softener, E = 40 kPa (Fallahi et al., Sec. 4). '
                'Paper gives the pooled band 2.4..2.7 1/m for both phantoms; nominal 2.65 1/m '
                'chosen in the upper half because the stiffer gel exerts higher reaction forces.'
            ),
        ),
        TissuePreset(
            name='rucker_phantom',
            curvature_per_m=1.0 / 0.128,
            curvature_range_per_m=(1.0 / 0.128, 1.0 / 0.128),
            youngs_modulus_pa=None,
            description=(
                'SIM-TEST ballistic gel (Corbin), radius of curvature 12.8 cm fitted to one '
                'insertion without rotation (Rucker et al., Sec. IX-A).'
            ),
        ),
        TissuePreset(
            name='rucker_liver',
            curvature_per_m=1.0 / 0.40,
            curvature_range_per_m=(1.0 / 0.40, 1.0 / 0.40),
            youngs_modulus_pa=None,
            description=(
                'Ex vivo bovine liver, radius of curvature 40 cm (Rucker et al., Sec. IX-A).'
            ),
        ),
    )
}


#: tissue plug-ins that cannot be used: entry-point name -> the reason (names the entry point)
BROKEN_PRESETS: dict[str, str] = {}


def _load_plugins() -> None:
    """Presets of installed packages (entry-point group ``needle_steering.tissues``, each a
    :class:`TissuePreset`); a broken one is kept in :data:`BROKEN_PRESETS` with the reason."""
    from needle_plant.plugins import load_group

    for plugin in load_group('tissues'):
        if plugin.ok and not isinstance(plugin.obj, TissuePreset):
            plugin = plugin.broken(
                f'is a {type(plugin.obj).__name__}, not a needle_plant.tissue.TissuePreset'
            )
        elif plugin.ok and plugin.obj.name in PRESETS:
            plugin = plugin.broken(f'names the preset {plugin.obj.name!r}, which exists already')
        if plugin.ok:
            PRESETS[plugin.obj.name] = plugin.obj
        else:
            BROKEN_PRESETS[plugin.name] = plugin.error or 'did not load'


_load_plugins()


def get_preset(name: str) -> TissuePreset:
    """Return the preset called ``name``; TissueError lists the known names otherwise."""
    if isinstance(name, str) and name in BROKEN_PRESETS:
        raise TissueError(BROKEN_PRESETS[name])
    try:
        return PRESETS[name]
    except KeyError:
        known = ', '.join(sorted(PRESETS))
        raise TissueError(f'unknown tissue preset {name!r}; known presets: {known}') from None


# --------------------------------------------------------------------------- motion


class MotionProfile(abc.ABC):
    """Displacement [m] of a material point (the target) vs time t [s]."""

    @abc.abstractmethod
    def displacement(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """Displacement at time t_s [s]; shape t_s.shape + (3,) [m]."""

    @staticmethod
    def none() -> NoMotion:
        """A target that does not move."""
        return NoMotion()

    @staticmethod
    def ramp_hold(displacement_m: ArrayLike, t_start_s: float, t_end_s: float) -> RampHoldMotion:
        """Raised-cosine ramp to ``displacement_m`` over [t_start_s, t_end_s], then hold."""
        return RampHoldMotion(displacement_m, t_start_s, t_end_s)

    @staticmethod
    def sinusoid(
        amplitude_m: ArrayLike, period_s: float, phase_rad: float = 0.0
    ) -> SinusoidalMotion:
        """Breathing-like periodic motion ``amplitude_m * sin(2 pi t / period_s + phase)``."""
        return SinusoidalMotion(amplitude_m, period_s, phase_rad)


class NoMotion(MotionProfile):
    """Zero displacement at all times."""

    def displacement(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """Zeros with shape t_s.shape + (3,)."""
        return np.zeros((*np.shape(t_s), 3))

    def __repr__(self) -> str:
        return 'NoMotion()'


class RampHoldMotion(MotionProfile):
    """Smooth push: 0 before t_start_s, raised cosine up to ``displacement_m``, then hold.

    The raised cosine has zero velocity at both ends, like a hand pressing on
    the surface and then holding still.
    """

    def __init__(self, displacement_m: ArrayLike, t_start_s: float, t_end_s: float) -> None:
        self.displacement_m = finite_vector3('displacement_m', displacement_m, error=TissueError)
        self.t_start_s = _finite('t_start_s', t_start_s)
        self.t_end_s = _finite('t_end_s', t_end_s)
        if self.t_end_s <= self.t_start_s:
            raise TissueError(
                f't_end_s must be > t_start_s = {self.t_start_s} s, got {self.t_end_s} s'
            )

    @property
    def magnitude_m(self) -> float:
        """Final displacement magnitude [m]."""
        return float(np.linalg.norm(self.displacement_m))

    def displacement(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """Displacement [m], shape t_s.shape + (3,)."""
        t = np.asarray(t_s, dtype=float)
        x = np.clip((t - self.t_start_s) / (self.t_end_s - self.t_start_s), 0.0, 1.0)
        w = 0.5 * (1.0 - np.cos(np.pi * x))
        return w[..., None] * self.displacement_m

    def __repr__(self) -> str:
        return (
            f'RampHoldMotion({self.displacement_m.tolist()}, '
            f't_start_s={self.t_start_s}, t_end_s={self.t_end_s})'
        )


class SinusoidalMotion(MotionProfile):
    """Periodic (breathing-like) motion ``amplitude_m * sin(2 pi t / period_s + phase_rad)``."""

    def __init__(self, amplitude_m: ArrayLike, period_s: float, phase_rad: float = 0.0) -> None:
        self.amplitude_m = finite_vector3('amplitude_m', amplitude_m, error=TissueError)
        self.period_s = _finite('period_s', period_s)
        if self.period_s <= 0:
            raise TissueError(f'period_s must be > 0, got {self.period_s}')
        self.phase_rad = _finite('phase_rad', phase_rad)

    def displacement(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """Displacement [m], shape t_s.shape + (3,)."""
        t = np.asarray(t_s, dtype=float)
        s = np.sin(2.0 * np.pi * t / self.period_s + self.phase_rad)
        return s[..., None] * self.amplitude_m

    def __repr__(self) -> str:
        return (
            f'SinusoidalMotion({self.amplitude_m.tolist()}, period_s={self.period_s}, '
            f'phase_rad={self.phase_rad})'
        )


@dataclass(frozen=True)
class RuckerDeformationCase:
    """One trial of Rucker Table III.

    Attributes:
        trial: trial number in the table (1..4).
        target_displacement_m: reported target displacement magnitude [m].
        paper_tip_error_m: reported final tip error [m], for comparison.
        motion: the assumed target motion profile.
    """

    trial: int
    target_displacement_m: float
    paper_tip_error_m: float
    motion: RampHoldMotion


# Rucker Table III: target displacement and tip error [mm] per trial.
_RUCKER_TABLE_III = ((1, 9.1, 1.4), (2, 6.5, 0.7), (3, 11.3, 1.3), (4, 10.3, 0.9))


def rucker_deformation_profiles(
    *,
    insertion_duration_s: float = 17.0,
    ramp_fraction: tuple[float, float] = (0.3, 0.7),
    direction: ArrayLike = (0.0, -1.0, 0.0),
) -> list[RuckerDeformationCase]:
    """The four deformation trials of Rucker Table III as target motion profiles.

    Assumptions (the paper gives only the magnitudes and Fig. 8): the phantom was
    pushed downward on its surface near the target coil during insertion; with
    the needle inserted along the tissue z axis "downward" is lateral, taken as
    the -y axis of the tissue frame (override with ``direction``). The push is a
    raised-cosine ramp over the middle of the insertion (``ramp_fraction`` of an
    ``insertion_duration_s`` ~ 17 s run, which is what ~100 mm targets need at the
    paper's insertion speeds), then held until the end.

    Args:
        insertion_duration_s: assumed duration of one insertion [s].
        ramp_fraction: start and end of the ramp as fractions of the duration.
        direction: push direction in the tissue frame, shape (3,); normalised here.

    Returns:
        One :class:`RuckerDeformationCase` per trial, in table order.
    """
    duration = _finite('insertion_duration_s', insertion_duration_s)
    if duration <= 0:
        raise TissueError(f'insertion_duration_s must be > 0, got {duration}')
    f0, f1 = (_finite('ramp_fraction', f) for f in ramp_fraction)
    if not 0.0 <= f0 < f1 <= 1.0:
        raise TissueError(f'ramp_fraction must satisfy 0 <= start < end <= 1, got ({f0}, {f1})')
    d = finite_vector3('direction', direction, error=TissueError)
    norm = float(np.linalg.norm(d))
    if norm == 0.0:
        raise TissueError('direction must be non-zero, got [0.0, 0.0, 0.0]')
    d = d / norm
    return [
        RuckerDeformationCase(
            trial=trial,
            target_displacement_m=mag_mm * 1e-3,
            paper_tip_error_m=err_mm * 1e-3,
            motion=RampHoldMotion(mag_mm * 1e-3 * d, f0 * duration, f1 * duration),
        )
        for trial, mag_mm, err_mm in _RUCKER_TABLE_III
    ]


#: Names of the motion profiles a scenario can choose (plant tissue_motion, planner target_motion).
MOTION_NAMES = ('none', 'table3_case1', 'table3_case2', 'table3_case3', 'table3_case4')


def motion_profile(name: str) -> MotionProfile:
    """The motion profile called ``name`` (one of :data:`MOTION_NAMES`).

    'table3_caseN' is trial N of Rucker Table III as given by
    :func:`rucker_deformation_profiles` with its default (17 s) insertion duration,
    the same profiles the rucker-targets study uses.
    """
    if name == 'none':
        return NoMotion()
    if name in MOTION_NAMES:
        trial = int(name.removeprefix('table3_case'))
        return rucker_deformation_profiles()[trial - 1].motion
    raise TissueError(f'unknown motion profile {name!r}; known: {", ".join(MOTION_NAMES)}')


# --------------------------------------------------------------------------- tissue


@dataclass(frozen=True)
class _Mode:
    wavenumber_per_m: float
    phase_rad: float
    weight: float


@dataclass
class Tissue:
    """Path curvature k(depth) of one tissue sample, plus the target's motion.

    k(z) = k0 * L(z) * (1 + a * sum_i w_i sin(2 pi z / lambda_i + phi_i)) with
    sum_i w_i = 1, so the inhomogeneity stays within +-a of the layered value
    and k >= 0 for a <= 1. L(z) blends the layer factors with tanh steps, a
    convex combination of the factors (hence >= 0 as well).

    Args:
        preset: a :class:`TissuePreset` or its name; None needs ``curvature_per_m``.
        curvature_per_m: nominal curvature k0 [1/m]; overrides the preset's value.
        inhomogeneity: relative amplitude a of the smooth depth-wise variation
            (0.05 = +-5 %), in [0, 1].
        rng: generator drawing the random wavelengths and phases; required when
            ``inhomogeneity > 0``.
        layers: (start_depth_m, curvature_factor) pairs, strictly increasing start
            depths [m]; the factor applies from its start depth on (1 before the first).
        layer_transition_m: length scale w of the tanh steps between layers [m].
        motion: target motion profile; None means no motion.
        n_modes: number of sinusoids in the inhomogeneity.
        wavelength_range_m: (min, max) wavelength of those sinusoids [m].
    """

    preset: TissuePreset | str | None = None
    curvature_per_m: float | None = None
    inhomogeneity: float = 0.0
    rng: np.random.Generator | None = field(default=None, repr=False)
    layers: Sequence[tuple[float, float]] = ()
    layer_transition_m: float = 1e-3
    motion: MotionProfile | None = None
    n_modes: int = 3
    wavelength_range_m: tuple[float, float] = (0.010, 0.060)

    def __post_init__(self) -> None:
        if isinstance(self.preset, str):
            self.preset = get_preset(self.preset)
        if self.curvature_per_m is None:
            if self.preset is None:
                raise TissueError('Tissue needs a preset or curvature_per_m, got neither')
            self.curvature_per_m = self.preset.curvature_per_m
        k0 = _finite('curvature_per_m', self.curvature_per_m)
        if k0 < 0:
            raise TissueError(f'curvature_per_m must be >= 0, got {k0}')
        self.curvature_per_m = k0
        amp = _finite('inhomogeneity', self.inhomogeneity)
        if not 0.0 <= amp <= 1.0:
            raise TissueError(f'inhomogeneity must be in [0, 1] (a fraction), got {amp}')
        self.inhomogeneity = amp
        self._modes = self._draw_modes()
        self._layers = self._check_layers()
        w = _finite('layer_transition_m', self.layer_transition_m)
        if w <= 0:
            raise TissueError(f'layer_transition_m must be > 0, got {w}')
        self.layer_transition_m = w
        if self.motion is None:
            self.motion = NoMotion()
        elif not isinstance(self.motion, MotionProfile):
            raise TissueError(f'motion must be a MotionProfile, got {type(self.motion).__name__}')

    def _draw_modes(self) -> tuple[_Mode, ...]:
        if self.inhomogeneity == 0.0:
            return ()
        if not isinstance(self.rng, np.random.Generator):
            raise TissueError(
                f'inhomogeneity = {self.inhomogeneity} > 0 needs rng, a numpy.random.Generator, '
                f'got {type(self.rng).__name__}'
            )
        if int(self.n_modes) != self.n_modes or self.n_modes < 1:
            raise TissueError(f'n_modes must be an integer >= 1, got {self.n_modes}')
        lo = _finite('wavelength_range_m[0]', self.wavelength_range_m[0])
        hi = _finite('wavelength_range_m[1]', self.wavelength_range_m[1])
        if not 0.0 < lo <= hi:
            raise TissueError(f'wavelength_range_m must satisfy 0 < min <= max, got ({lo}, {hi})')
        n = int(self.n_modes)
        # Log-uniform wavelengths spread the energy evenly over scales.
        lam = np.exp(self.rng.uniform(math.log(lo), math.log(hi), n))
        phase = self.rng.uniform(0.0, 2.0 * math.pi, n)
        weight = self.rng.uniform(0.5, 1.0, n)
        weight = weight / weight.sum()
        return tuple(
            _Mode(2.0 * math.pi / float(lam_i), float(ph), float(w))
            for lam_i, ph, w in zip(lam, phase, weight, strict=True)
        )

    def _check_layers(self) -> tuple[tuple[float, float], ...]:
        out: list[tuple[float, float]] = []
        for i, layer in enumerate(self.layers):
            try:
                start, factor = layer
            except (TypeError, ValueError) as err:
                raise TissueError(
                    f'layers[{i}] must be (start_depth_m, curvature_factor), got {layer!r}'
                ) from err
            start = _finite(f'layers[{i}] start_depth_m', start)
            factor = _finite(f'layers[{i}] curvature_factor', factor)
            if factor < 0:
                raise TissueError(f'layers[{i}] curvature_factor must be >= 0, got {factor}')
            if out and start <= out[-1][0]:
                raise TissueError(
                    f'layers must have strictly increasing start depths: layers[{i}] starts at '
                    f'{start} m, not after layers[{i - 1}] at {out[-1][0]} m'
                )
            out.append((start, factor))
        return tuple(out)

    @property
    def _k0(self) -> float:
        """curvature_per_m once __post_init__ has filled it from the preset [1/m]."""
        k0 = self.curvature_per_m
        assert k0 is not None, 'set by __post_init__'
        return k0

    @property
    def is_uniform(self) -> bool:
        """True if k does not depend on depth (no inhomogeneity, no layers)."""
        return not self._modes and not self._layers

    @property
    def curvature_range_per_m(self) -> tuple[float, float]:
        """Band of curvature a robust controller should assume [1/m] (the preset's)."""
        if isinstance(self.preset, TissuePreset):
            return self.preset.curvature_range_per_m
        return (self._k0, self._k0)

    def curvature(self, depth_m: ArrayLike) -> float | NDArray[np.float64]:
        """Path curvature k [1/m] at tip depth(s) ``depth_m`` [m].

        A Python/numpy scalar gives a float (fast path used by the plant every
        servo substep); an array gives an array of the same shape.
        """
        if isinstance(depth_m, (float, int, np.floating, np.integer)):
            return self._curvature_scalar(float(depth_m))
        z = np.asarray(depth_m, dtype=float)
        if z.ndim == 0:
            return self._curvature_scalar(float(z))
        if not np.all(np.isfinite(z)):
            raise TissueError(f'depth_m must be finite, got {z[~np.isfinite(z)][:3].tolist()}')
        k = np.full(z.shape, float(self._k0))
        if self._layers:
            w = self.layer_transition_m
            factor = np.ones(z.shape)
            prev = 1.0
            for start, f in self._layers:
                factor += (f - prev) * 0.5 * (1.0 + np.tanh((z - start) / w))
                prev = f
            k *= factor
        if self._modes:
            var = np.zeros(z.shape)
            for m in self._modes:
                var += m.weight * np.sin(m.wavenumber_per_m * z + m.phase_rad)
            k *= 1.0 + self.inhomogeneity * var
        return np.maximum(k, 0.0)

    def _curvature_scalar(self, z: float) -> float:
        if not math.isfinite(z):
            raise TissueError(f'depth_m must be finite, got {z}')
        k0 = self.curvature_per_m  # read inline, not through _k0: this runs every substep
        assert k0 is not None, 'set by __post_init__'
        k = float(k0)
        if self._layers:
            w = self.layer_transition_m
            factor = 1.0
            prev = 1.0
            for start, f in self._layers:
                factor += (f - prev) * 0.5 * (1.0 + math.tanh((z - start) / w))
                prev = f
            k *= factor
        if self._modes:
            var = 0.0
            for m in self._modes:
                var += m.weight * math.sin(m.wavenumber_per_m * z + m.phase_rad)
            k *= 1.0 + self.inhomogeneity * var
        return max(k, 0.0)

    def max_curvature_gradient_per_m2(self) -> float:
        """Upper bound of |dk/dz| [1/m^2] over all depths (for smoothness checks)."""
        k0 = float(self._k0)
        factors = [1.0] + [f for _, f in self._layers]
        f_max = max(factors)
        f_span = sum(abs(b - a) for a, b in itertools.pairwise(factors))
        a = self.inhomogeneity
        # d/dz of 0.5 (1 + tanh(x / w)) peaks at 1 / (2 w).
        dlayer = f_span / (2.0 * self.layer_transition_m)
        dvar = sum(m.weight * m.wavenumber_per_m for m in self._modes)
        return k0 * (dlayer * (1.0 + a) + f_max * a * dvar)

    def target_displacement(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """Displacement of the target [m] at time t_s [s], shape t_s.shape + (3,)."""
        assert self.motion is not None, 'set by __post_init__'
        return self.motion.displacement(t_s)
