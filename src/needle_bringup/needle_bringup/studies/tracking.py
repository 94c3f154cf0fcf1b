"""`needle study tracking`: the ultrasound sensing chain on generated insertions.

Fallahi-controlled insertions (straight and obstacle paths) with transverse
B-mode frames generated at the probe plane every 0.05 s, the needle detected in
each frame (gated by the Kalman filter's prediction), the constant-velocity KF
on the fixes (what the controller uses) and, as a passenger, the UKF on the
needle kinematics with the encoders' inputs, which estimates the full tip pose
from those position fixes alone. Per case: detection rate, detection error RMS
(against the simulation's truth: the shaft point in the image plane), KF error
RMS, UKF orientation error, mean NEES / NIS with their 95 % chi-square bands,
and the cost of imaging and detection per frame. A PNG strip of tracker
overlays (truth +, detection o, prediction x, gate circle) is saved for people
to look at.

Two further parts (issue 14):

* the detection error's autocorrelation 0.5 s apart (``detection_error_autocorr_0p5s``, lateral,
  both axes pooled) in every case, and a sweep of the insertion (probe) speed beside what the
  slice-thickness model predicts: frames Delta = v * 0.5 s apart see scatterer fields whose
  complex correlation is exp(-Delta^2 / (4 sigma_e^2)) (sigma_e = slice thickness / 2.355);
* the detector on labelled frame sets of every appearance family
  (:mod:`needle_tracker.appearance`), the painted generator and the SIMUS (pymust) frames, with
  default arguments: detection rate, median / p90 centre error [px] and false detections on
  needle-free frames with boundaries, lines and spots (``families``).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from needle_bringup import builders
from needle_bringup.simulate import InsertionResult, LoopConfig, run_insertion
from needle_bringup.studies import common
from needle_bringup.studies.fallahi_common import (
    FEEDBACK_PERIOD_S,
    INSERTION_SPEED_MPS,
    K_BOUNDS_PER_M,
)
from needle_controller.registry import make_controller
from needle_plant.plant import NeedlePlant
from needle_tracker import appearance
from needle_tracker.consistency import chi2_band
from needle_tracker.detector import detect_needle
from needle_tracker.imaging import ImagerParams
from needle_tracker.overlay import save_strip

NAME = 'tracking'
HELP = 'Ultrasound tracking: detection, KF and UKF accuracy, NEES/NIS, timing'

# Noise levels of the generated frames: speckle strength and electronic noise floor [dB].
LEVELS = {'low': (0.6, -60.0), 'default': (1.0, -52.0), 'high': (1.0, -42.0)}
DISTRACTORS = {'none': (0, 0), 'distractors': (3, 8)}
SPEEDS_MPS = (1e-3, 2e-3, 4e-3, 8e-3)
QUICK_SPEEDS_MPS = (2e-3, 4e-3)
LAG_S = 0.5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--depth-mm',
        type=common.positive_float,
        default=80.0,
        help='insertion depth of each run [mm] (default 80)',
    )
    parser.add_argument(
        '--levels',
        default='low,default,high',
        help='noise levels, comma-separated from low,default,high (default all)',
    )
    parser.add_argument('--quick', action='store_true', help='straight path only, no distractors')
    common.add_common_arguments(parser)


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    levels = common.names_from(args.levels, LEVELS, '--levels')
    depth = args.depth_mm * 1e-3
    scenarios = ['straight'] if args.quick else ['straight', 'obstacle']
    distractors = ['none'] if args.quick else list(DISTRACTORS)
    cases = [(s, lv, d) for s in scenarios for lv in levels for d in distractors]
    rows: list[dict[str, Any]] = []
    overlays: list[Any] = []
    with common.progress(console, 'tracking', len(cases)) as advance:
        for i, (scenario, level, distr) in enumerate(cases):
            rng = np.random.default_rng([args.seed, i])
            speckle, noise_db = LEVELS[level]
            n_bound, n_spots = DISTRACTORS[distr]
            tissue = builders.make_tissue('fallahi_tissue1', rng)
            alpha0, beta0 = rng.normal(0.0, np.deg2rad(0.5), size=2)
            plant = builders.make_plant(tissue, alpha0_rad=alpha0, beta0_rad=beta0)
            imager = {
                'speckle_strength': speckle,
                'noise_db': noise_db,
                'n_boundaries': n_bound,
                'n_spots': n_spots,
                'distractor_depth_m': depth / 2,
            }
            r = _ultrasound_insertion(
                plant,
                rng,
                scenario,
                INSERTION_SPEED_MPS,
                depth,
                imager,
                ukf_passenger=True,
                debug_frames=8 if i == len(cases) - 1 else 0,
            )
            overlays.extend(r.debug_overlays)
            rows.append(
                {
                    'scenario': scenario,
                    'noise': level,
                    'distractors': distr,
                    'frames': r.sensing['frames'],
                    **r.sensing,
                    'control_mae_mm': float(
                        np.mean(np.abs(r.tip_m[:, :2] - r.desired_m[:, :2])) * 1e3
                    ),
                }
            )
            advance()
    speeds = _speed_sweep(args, console)
    families = detector_families(args, console)
    # Samples within one insertion are correlated; the band treats each case as one sample.
    result: dict[str, Any] = {
        'study': NAME,
        'seed': args.seed,
        'depth_mm': args.depth_mm,
        'cases': rows,
        'speed_sweep': speeds,
        'families': families,
        'bands_95_one_sample_per_case': {
            'kf_nees_dof2': chi2_band(2, len(rows)),
            'nis_dof3': chi2_band(3, len(rows)),
        },
    }
    _print(console, rows)
    _print_extra(console, speeds, families)
    plot = lambda folder: _plot(rows, overlays, folder)  # noqa: E731 (one-line deferral)
    return common.finish(args, console, NAME, result, plot)


def _ultrasound_insertion(
    plant: NeedlePlant,
    rng: np.random.Generator,
    scenario: str,
    speed_mps: float,
    depth_m: float,
    imager: dict[str, Any],
    **loop: Any,
) -> InsertionResult:
    """One Fallahi-controlled insertion (PWM sliding mode at `speed_mps` [m/s] to `depth_m`
    [m] along the 'straight' or 'obstacle' path) with ultrasound feedback from frames
    generated with the imager parameters `imager`; `loop`: further LoopConfig fields."""
    path = builders.fallahi_path(
        scenario, depth_m=max(depth_m, 0.09), k_min_per_m=K_BOUNDS_PER_M[0]
    )
    law = make_controller(
        'fallahi_pwm_smc',
        k_lo_per_m=K_BOUNDS_PER_M[0],
        k_hi_per_m=K_BOUNDS_PER_M[1],
        insertion_speed_mps=speed_mps,
        target_depth_m=depth_m,
    )
    cfg = LoopConfig(
        control_period_s=FEEDBACK_PERIOD_S,
        duration_s=1.3 * depth_m / speed_mps,
        feedback='ultrasound',
        depth_end_m=depth_m,
        curvature_estimate_per_m=builders.preset_curvature('fallahi_tissue1'),
        imager_params=imager,
        **loop,
    )
    return run_insertion(plant, law, cfg, rng, path=path)


def _insertion(args, seed_i: int, speed_mps: float, depth: float) -> dict[str, Any]:
    """One straight insertion with default imaging and its own seed; its sensing stats."""
    rng = np.random.default_rng([args.seed, seed_i])
    plant = builders.make_plant(builders.make_tissue('fallahi_tissue1', rng))
    return _ultrasound_insertion(plant, rng, 'straight', speed_mps, depth, {}).sensing


def _speed_sweep(args, console: Console) -> list[dict[str, Any]]:
    """Detection-error autocorrelation at 0.5 s vs insertion speed, beside the model."""
    speeds = QUICK_SPEEDS_MPS if args.quick else SPEEDS_MPS
    sigma_e = ImagerParams().elevation_sigma_m
    out = []
    with common.progress(console, 'speed sweep', len(speeds)) as advance:
        for j, v in enumerate(speeds):
            # the same travel (so as many decorrelation lengths) at every speed
            st = _insertion(args, 100 + j, v, min(args.depth_mm * 1e-3, 0.06))
            travel = v * LAG_S
            out.append(
                {
                    'speed_mm_s': v * 1e3,
                    'travel_at_lag_mm': travel * 1e3,
                    'detection_error_autocorr_0p5s': st['detection_error_autocorr_0p5s'],
                    'model_autocorr_0p5s': float(np.exp(-(travel**2) / (4.0 * sigma_e**2))),
                    'detection_rms_mm': st['detection_rms_mm'],
                    'kf_mean_nees': st['kf_mean_nees'],
                }
            )
            advance()
    return out


def detector_families(args, console: Console) -> list[dict[str, Any]]:
    """The detector (default arguments, no prior) on every appearance family's frames."""
    ins, per = (4, 8) if args.quick else (10, 12)

    def detect(f: appearance.LabeledFrame):
        d = detect_needle(f.image, needle_diameter_px=f.needle_diameter_px)
        return None if d is None else (d.row, d.col)

    names = [*appearance.FAMILIES, 'painted', 'simus']
    out = []
    with common.progress(console, 'families', len(names)) as advance:
        for name in names:
            if name == 'painted':
                frames = appearance.painted_frames(seed=args.seed, n=ins * per)
                free = appearance.painted_frames(seed=args.seed, n=ins * per // 2, needle=False)
            elif name == 'simus':
                frames, free = appearance.simus_frames(True), appearance.simus_frames(False)
            else:
                frames = appearance.family_frames(
                    name, seed=args.seed, insertions=ins, per_insertion=per
                )
                free = appearance.family_frames(
                    name, seed=args.seed, insertions=ins // 2, per_insertion=per, needle=False
                )
            row = appearance.evaluate(frames, free, detect, family=name)
            row['held_out'] = name not in appearance.DEVELOPMENT_FAMILIES
            out.append(row)
            advance()
    return out


def _print_extra(console: Console, speeds, families) -> None:
    sw = Table(title=f'Detection-error autocorrelation at {LAG_S} s vs insertion speed')
    for col in ('speed mm/s', 'travel mm', 'measured', 'slice model', 'det. RMS mm', 'KF NEES'):
        sw.add_column(col, justify='right')
    for r in speeds:
        sw.add_row(
            f'{r["speed_mm_s"]:.0f}',
            f'{r["travel_at_lag_mm"]:.1f}',
            f'{r["detection_error_autocorr_0p5s"]:.2f}',
            f'{r["model_autocorr_0p5s"]:.2f}',
            f'{r["detection_rms_mm"]:.3f}',
            f'{r["kf_mean_nees"]:.2f}',
        )
    console.print(sw)
    ft = Table(title='Detector on appearance families (default arguments, no prior)')
    for col in ('family', 'frames', 'det. rate', 'median px', 'p90 px', 'false det.', 'set'):
        ft.add_column(col, justify='right')
    for r in families:
        ft.add_row(
            r['family'],
            str(r['frames']),
            f'{r["detection_rate"] * 100:.1f} %',
            f'{r["median_error_px"]:.2f}',
            f'{r["p90_error_px"]:.2f}',
            f'{r["false_detection_rate"] * 100:.1f} % of {r["free_frames"]}',
            'held out' if r['held_out'] else 'development',
        )
    console.print(ft)


def _print(console: Console, rows: list[dict[str, Any]]) -> None:
    def case(r):
        return r['scenario'], r['noise'], 'yes' if r['distractors'] != 'none' else 'no'

    acc = Table(title='Ultrasound tracking accuracy (simulation)')
    cols = ('path', 'noise', 'distr.', 'det. rate', 'det. RMS mm', 'ac 0.5 s', 'KF RMS mm')
    for col in (*cols, 'UKF ori deg'):
        acc.add_column(col, justify='right')
    for r in rows:
        acc.add_row(
            *case(r),
            f'{r["detection_rate"] * 100:.1f} %',
            f'{r["detection_rms_mm"]:.3f}',
            f'{r["detection_error_autocorr_0p5s"]:.2f}',
            f'{r["kf_rms_mm"]:.3f}',
            f'{r["ukf_orientation_rms_deg"]:.2f}',
        )
    console.print(acc)
    con = Table(title='Consistency (mean NEES / NIS) and cost per frame')
    for col in ('path', 'noise', 'distr.', 'KF NEES', 'KF NIS', 'UKF NIS', 'img ms', 'det ms'):
        con.add_column(col, justify='right')
    for r in rows:
        con.add_row(
            *case(r),
            f'{r["kf_mean_nees"]:.2f}',
            f'{r["kf_mean_nis"]:.2f}',
            f'{r["ukf_mean_nis"]:.2f}',
            f'{r["render_ms_median"]:.2f}',
            f'{r["detect_ms_median"]:.2f}',
        )
    console.print(con)
    console.print(
        'a consistent filter has mean NEES 2 (KF, lateral position) and NIS 3; '
        'published 2D needle tracking is 0.1-0.3 mm RMS.'
    )


def _plot(rows, overlays, folder) -> list:
    plt = common.plt()
    paths = []
    fig, ax = plt.subplots(figsize=(8, 4))
    labels = [
        f'{r["scenario"][:4]}/{r["noise"]}/{"D" if r["distractors"] != "none" else "-"}'
        for r in rows
    ]
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r['detection_rms_mm'] for r in rows], 0.4, label='detection RMS')
    ax.bar(x + 0.2, [r['kf_rms_mm'] for r in rows], 0.4, label='KF RMS')
    ax.set_xticks(x, labels, rotation=45, ha='right', fontsize=8)
    ax.set_ylabel('lateral error RMS [mm]')
    ax.set_title('Ultrasound tracking accuracy per case')
    ax.legend()
    ax.grid(alpha=0.3, axis='y')
    fig.tight_layout()
    p = folder / 'tracking_accuracy.png'
    fig.savefig(p, dpi=120)
    plt.close(fig)
    paths.append(p)
    if overlays:
        paths.append(save_strip(overlays, folder / 'tracking_frames.png', columns=4))
    return paths
