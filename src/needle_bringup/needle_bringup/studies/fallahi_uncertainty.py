"""`needle study fallahi-uncertainty`: Fallahi §4.1 / Fig. 4, robustness to curvature error.

The obstacle-avoidance path (obstacle of radius 2 mm at 80 mm depth, path bending
in y) is followed with the controller designed for the nominal k = 0.0025 1/mm
and the bounds of §4.2, while the true curvature is off by -20 % .. +20 %.
Fig. 4(a): error norm |e| = sqrt(e_x^2 + e_y^2) vs depth per k; Fig. 4(b): the
maximum error vs the uncertainty. Like the paper's Simulink study, sensing is
ideal by default (exact position and velocity) so that only the curvature error acts;
--feedback ultrasound puts the generated B-mode frames, the detector and the KF in the loop.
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
    DEPTH_M,
    FEEDBACK_PERIOD_S,
    INSERTION_SPEED_MPS,
    K_BOUNDS_PER_M,
    LAW_PARAMS,
    realism_params,
    rig_plant,
)
from needle_controller.registry import make_controller

NAME = 'fallahi-uncertainty'
HELP = 'Fallahi Fig. 4: obstacle path with -20..+20 percent curvature uncertainty'
K_NOMINAL_PER_M = 2.5  # Fallahi §4.1: 0.0025 1/mm


def _percent_list(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(',')]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'expected comma-separated percentages, got {text!r}'
        ) from None
    for v in values:
        if not -90.0 < v < 300.0:
            raise argparse.ArgumentTypeError(f'uncertainty {v} % outside (-90, 300) %')
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--uncertainty',
        type=_percent_list,
        default=[-20.0, -10.0, 0.0, 10.0, 20.0],
        metavar='P1,P2,...',
        help='curvature errors in percent of the nominal 0.0025 1/mm (default -20,-10,0,10,20)',
    )
    common.add_feedback_argument(parser, 'ground_truth')
    common.add_realism_argument(parser)
    common.add_common_arguments(parser)


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    path = builders.fallahi_path('obstacle', depth_m=DEPTH_M, k_min_per_m=K_BOUNDS_PER_M[0])
    rows = []
    runs = []
    with common.progress(console, 'fallahi-uncertainty', len(args.uncertainty)) as advance:
        for i, pct in enumerate(args.uncertainty):
            rng = np.random.default_rng([args.seed, i])
            k = K_NOMINAL_PER_M * (1.0 + pct / 100.0)
            tissue = builders.make_tissue('fallahi_tissue1', rng, curvature_per_m=k)
            plant_p, tracker_p = realism_params(args.realism, 'fallahi_tissue1')
            realism_rng = np.random.default_rng([args.seed, i, 1])
            plant = rig_plant(tissue, plant_p, DEPTH_M, realism_rng)
            controller = make_controller('fallahi_pwm_smc', **LAW_PARAMS)
            cfg = LoopConfig(
                control_period_s=FEEDBACK_PERIOD_S,
                duration_s=1.3 * DEPTH_M / INSERTION_SPEED_MPS,
                feedback=args.feedback,
                depth_end_m=DEPTH_M,
                tracker_params=tracker_p if args.feedback in ('kf', 'em') else {},
            )
            r = run_insertion(plant, controller, cfg, rng, path=path)
            err = r.tip_m[:, :2] - r.desired_m[:, :2]
            norm = np.hypot(err[:, 0], err[:, 1])
            # what a measurement would say: the estimate against the path at its own depth
            assert r.desired_measured_m is not None  # run_insertion fills it
            meas = r.estimate_m[:, :2] - r.desired_measured_m[:, :2]
            mnorm = np.hypot(meas[:, 0], meas[:, 1])
            rows.append(
                {
                    'uncertainty_percent': pct,
                    'k_per_m': k,
                    'max_error_mm': float(np.max(norm) * 1e3),
                    'mean_error_mm': float(np.mean(norm) * 1e3),
                    'final_error_mm': float(norm[-1] * 1e3),
                    'measured_max_error_mm': float(np.max(mnorm) * 1e3),
                    'measured_mean_error_mm': float(np.mean(mnorm) * 1e3),
                }
            )
            runs.append((pct, r.tip_m[:, 2], norm))
            advance()
    table = Table(title='Fallahi Fig. 4: error norm vs curvature uncertainty (obstacle path)')
    cols = (
        'uncertainty [%]',
        'k [1/mm]',
        'max |e| [mm]',
        'mean |e| [mm]',
        'final |e| [mm]',
        'measured max |e| [mm]',
    )
    for col in cols:
        table.add_column(col, justify='right')
    for row in rows:
        table.add_row(
            f'{row["uncertainty_percent"]:+.0f}',
            f'{row["k_per_m"] * 1e-3:.5f}',
            f'{row["max_error_mm"]:.3f}',
            f'{row["mean_error_mm"]:.3f}',
            f'{row["final_error_mm"]:.3f}',
            f'{row["measured_max_error_mm"]:.3f}',
        )
    console.print(table)
    console.print(
        'paper (Fig. 4): the error is larger for smaller curvature; the maximum error is '
        'largest for the smallest k.'
    )
    result = {
        'study': NAME,
        'seed': args.seed,
        'feedback': args.feedback,
        'realism': args.realism,
        'cases': rows,
    }
    return common.finish(args, console, NAME, result, lambda folder: _plot(runs, rows, folder))


def _plot(runs, rows, out) -> list:
    plt = common.plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for pct, depth, norm in runs:
        ax.plot(depth * 1e3, norm * 1e3, label=f'k {pct:+.0f} %')
    ax.set_xlabel('depth [mm]')
    ax.set_ylabel('|e| [mm]')
    ax.set_title('Fallahi Fig. 4(a) analogue: error norm vs depth')
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    pa = out / 'fallahi_uncertainty_error.png'
    fig.savefig(pa, dpi=120)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot([r['uncertainty_percent'] for r in rows], [r['max_error_mm'] for r in rows], 'o-')
    ax.set_xlabel('curvature uncertainty [%]')
    ax.set_ylabel('max |e| [mm]')
    ax.set_title('Fallahi Fig. 4(b) analogue: maximum error')
    ax.grid(alpha=0.3)
    fig.tight_layout()
    pb = out / 'fallahi_uncertainty_max.png'
    fig.savefig(pb, dpi=120)
    plt.close(fig)
    return [pa, pb]
