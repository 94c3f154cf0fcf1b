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
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from needle_bringup import builders
from needle_bringup.simulate import LoopConfig, run_insertion
from needle_bringup.studies import common
from needle_bringup.studies.fallahi_common import (
    FEEDBACK_PERIOD_S,
    INSERTION_SPEED_MPS,
    K_BOUNDS_PER_M,
)
from needle_controller.registry import make_controller
from needle_tracker.consistency import chi2_band
from needle_tracker.overlay import save_strip

NAME = 'tracking'
HELP = 'Ultrasound tracking: detection, KF and UKF accuracy, NEES/NIS, timing'

# Noise levels of the generated frames: speckle strength and electronic noise floor [dB].
LEVELS = {'low': (0.6, -60.0), 'default': (1.0, -52.0), 'high': (1.0, -42.0)}
DISTRACTORS = {'none': (0, 0), 'distractors': (3, 8)}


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


def _levels(text: str) -> list[str]:
    chosen = [v.strip() for v in text.split(',') if v.strip()]
    bad = [v for v in chosen if v not in LEVELS]
    if not chosen or bad:
        raise ValueError(f'--levels takes names from {",".join(LEVELS)}, got {text!r}')
    return chosen


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    levels = _levels(args.levels)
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
            path = builders.fallahi_path(
                scenario, depth_m=max(depth, 0.09), k_min_per_m=K_BOUNDS_PER_M[0]
            )
            law = make_controller(
                'fallahi_pwm_smc',
                k_lo_per_m=K_BOUNDS_PER_M[0],
                k_hi_per_m=K_BOUNDS_PER_M[1],
                insertion_speed_mps=INSERTION_SPEED_MPS,
                target_depth_m=depth,
            )
            cfg = LoopConfig(
                control_period_s=FEEDBACK_PERIOD_S,
                duration_s=1.3 * depth / INSERTION_SPEED_MPS,
                feedback='ultrasound',
                depth_end_m=depth,
                ukf_passenger=True,
                curvature_estimate_per_m=builders.preset_curvature('fallahi_tissue1'),
                imager_params={
                    'speckle_strength': speckle,
                    'noise_db': noise_db,
                    'n_boundaries': n_bound,
                    'n_spots': n_spots,
                    'distractor_depth_m': depth / 2,
                },
                debug_frames=8 if i == len(cases) - 1 else 0,
            )
            r = run_insertion(plant, law, cfg, rng, path=path)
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
    # Samples within one insertion are correlated; the band treats each case as one sample.
    result: dict[str, Any] = {
        'study': NAME,
        'seed': args.seed,
        'depth_mm': args.depth_mm,
        'cases': rows,
        'bands_95_one_sample_per_case': {
            'kf_nees_dof2': chi2_band(2, len(rows)),
            'nis_dof3': chi2_band(3, len(rows)),
        },
    }
    _print(console, rows)
    plot = lambda folder: _plot(rows, overlays, folder)  # noqa: E731 (one-line deferral)
    return common.finish(args, console, NAME, result, plot)


def _print(console: Console, rows: list[dict[str, Any]]) -> None:
    def case(r):
        return r['scenario'], r['noise'], 'yes' if r['distractors'] != 'none' else 'no'

    acc = Table(title='Ultrasound tracking accuracy (simulation)')
    for col in ('path', 'noise', 'distr.', 'det. rate', 'det. RMS mm', 'KF RMS mm', 'UKF ori deg'):
        acc.add_column(col, justify='right')
    for r in rows:
        acc.add_row(
            *case(r),
            f'{r["detection_rate"] * 100:.1f} %',
            f'{r["detection_rms_mm"]:.3f}',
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
