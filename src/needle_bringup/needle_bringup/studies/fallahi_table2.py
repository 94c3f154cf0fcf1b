"""`needle study fallahi-table2`: the three cases of Fallahi Table 2, simulated.

Case 1: tissue 1, straight line; case 2: tissue 2, straight line; case 3:
tissue 1, obstacle-avoidance path (§4.1). v = 2 mm/s to 140 mm, curvature
bounds [0.0024, 0.0027] 1/mm, alpha* = beta* = 0.2 rad, |tan gamma*| = 1,
omega = 0.1 1/s, eta = 0.5 mm/s^2, position feedback every 0.05 s through a
noisy sensor and a constant-velocity Kalman filter. Trials differ by the
seeded true curvature (uniform in the bounds), depth-wise inhomogeneity,
sensor noise and initial misalignment. Errors are pooled over the trials of a
case (all samples of all insertions), giving the columns of Table 2. The
paper's numbers are experiments on plastisol; ours are simulations, so they
are put side by side, not expected to match digit for digit.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from needle_bringup.metrics import pool
from needle_bringup.studies import common
from needle_bringup.studies.fallahi_common import FallahiTrial, run_trial

NAME = 'fallahi-table2'
HELP = 'Fallahi Table 2: 3 cases x N trials of four-mode PWM sliding-mode steering'

CASES = (
    (1, 'fallahi_tissue1', 'straight'),
    (2, 'fallahi_tissue2', 'straight'),
    (3, 'fallahi_tissue1', 'obstacle'),
)
# Fallahi Table 2 (experiments), mm: (MAE, std, RMSE, max) for x then y.
PAPER_TABLE2_MM = {
    1: ((0.37, 0.4, 0.48, 1.5), (0.3, 0.31, 0.42, 0.6)),
    2: ((0.28, 0.26, 0.34, 0.94), (0.4, 0.44, 0.51, 1.4)),
    3: ((0.36, 0.33, 0.47, 0.83), (0.24, 0.25, 0.34, 1.08)),
}
_COLS = ('mae_mm', 'std_mm', 'rmse_mm', 'max_mm')


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--trials',
        type=common.positive_int,
        default=9,
        help='trials per case (default 9, as in the paper)',
    )
    common.add_workers_argument(parser)
    common.add_feedback_argument(parser, 'kf')
    common.add_common_arguments(parser)


def _one_trial(job: tuple[int, str, str, int, str], seed: int):
    case, tissue, scenario, trial, feedback = job
    rng = np.random.default_rng([seed, case, trial])
    return run_trial(FallahiTrial(tissue=tissue, scenario=scenario, feedback=feedback), rng)


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    cases_out: list[dict[str, Any]] = []
    runs: dict[int, list] = {}
    jobs = [
        (case, tissue, scenario, trial, args.feedback)
        for case, tissue, scenario in CASES
        for trial in range(args.trials)
    ]
    done: dict[tuple[int, int], Any] = {}
    with common.progress(console, 'fallahi-table2: trials', len(jobs)) as advance:
        for (case, _tissue, _scenario, trial, _fb), r in common.parallel_map(
            _one_trial, jobs, seed=args.seed, workers=args.workers
        ):
            done[(case, trial)] = r
            advance()
    for case, tissue, scenario in CASES:
        results = [done[(case, trial)] for trial in range(args.trials)]
        runs[case] = results
        err = [r.tip_m - r.desired_m for r in results]
        x = pool([e[:, 0] for e in err])
        y = pool([e[:, 1] for e in err])
        cases_out.append(
            {
                'case': case,
                'tissue': tissue,
                'scenario': scenario,
                'trials': args.trials,
                'x': x.as_dict(),
                'y': y.as_dict(),
                'total_rotation_rad_mean': float(
                    np.mean([r.metrics.total_rotation_rad for r in results])
                ),
                'mode_switches_mean': float(np.mean([r.metrics.mode_switches for r in results])),
                'end_reasons': sorted({r.end_reason for r in results}),
                'feedback': args.feedback,
                'sensing': [r.sensing for r in results],
            }
        )
    result = {'study': NAME, 'seed': args.seed, 'feedback': args.feedback, 'cases': cases_out}
    _print_table(console, cases_out, args.feedback)
    _print_sensing(console, cases_out)
    return common.finish(args, console, NAME, result, lambda folder: _plot(runs, folder))


def _print_table(console: Console, cases_out: list[dict[str, Any]], feedback: str) -> None:
    table = Table(
        title=f'Fallahi Table 2 [mm]: paper (experiments) vs ours (simulation, {feedback} feedback)'
    )
    for col in ('case', 'tissue, path', 'axis', 'source', 'MAE', 'std', 'RMSE', 'max'):
        table.add_column(col, justify='right' if col in ('MAE', 'std', 'RMSE', 'max') else 'left')
    for c in cases_out:
        paper = PAPER_TABLE2_MM[c['case']]
        for ai, axis in enumerate(('x', 'y')):
            label = f'{c["tissue"].removeprefix("fallahi_")}, {c["scenario"]}' if ai == 0 else ''
            case = str(c['case']) if ai == 0 else ''
            table.add_row(case, label, axis, 'paper', *(f'{v:.2f}' for v in paper[ai]))
            table.add_row(
                '', '', '', 'ours', *(f'{c[axis][col]:.2f}' for col in _COLS), end_section=ai == 1
            )
    console.print(table)
    console.print(
        'mean total rotation per insertion: '
        + ', '.join(
            f'case {c["case"]}: {np.rad2deg(c["total_rotation_rad_mean"]):.0f} deg'
            for c in cases_out
        )
    )


def _print_sensing(console: Console, cases_out: list[dict[str, Any]]) -> None:
    rows = [s for c in cases_out for s in c['sensing'] if 'detection_rms_mm' in s]
    if rows:
        rms = np.sqrt(np.nanmean([s['detection_rms_mm'] ** 2 for s in rows]))
        rate = np.mean([s['detection_rate'] for s in rows])
        console.print(
            f'ultrasound detection: rate {rate * 100:.1f} %, error RMS {rms:.3f} mm '
            f'over {sum(s["frames"] for s in rows)} frames'
        )


def _plot(runs: dict[int, list], out) -> list:
    plt = common.plt()
    paths = []
    fig, axes = plt.subplots(3, 3, figsize=(13, 9), sharex=True)
    for row, (case, results) in enumerate(sorted(runs.items())):
        r = results[0]
        depth_mm = r.tip_m[:, 2] * 1e3
        for col, axis in enumerate(('x', 'y')):
            ax = axes[row, col]
            ax.plot(depth_mm, r.tip_m[:, col] * 1e3, label='tip (truth)')
            ax.plot(depth_mm, r.desired_m[:, col] * 1e3, 'k--', label='desired')
            ax.plot(depth_mm, r.estimate_m[:, col] * 1e3, alpha=0.4, lw=0.8, label='KF estimate')
            ax.set_ylabel(f'case {case}: {axis} [mm]')
            ax.grid(alpha=0.3)
        axes[row, 2].step(depth_mm, r.modes, where='post')
        axes[row, 2].set_ylabel('mode')
        axes[row, 2].set_yticks([1, 2, 3, 4])
    axes[0, 0].legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel('depth [mm]')
    fig.suptitle('Fallahi Fig. 6 analogue: first trial of each case (simulation)')
    fig.tight_layout()
    p = out / 'fallahi_table2_trials.png'
    fig.savefig(p, dpi=110)
    plt.close(fig)
    paths.append(p)
    # 3D view of case 3 (Fallahi Fig. 7 analogue)
    if 3 in runs:
        r = runs[3][0]
        fig = plt.figure(figsize=(6, 5))
        ax = fig.add_subplot(projection='3d')
        ax.plot(r.tip_m[:, 2] * 1e3, r.tip_m[:, 0] * 1e3, r.tip_m[:, 1] * 1e3, label='tip')
        ax.plot(
            r.desired_m[:, 2] * 1e3,
            r.desired_m[:, 0] * 1e3,
            r.desired_m[:, 1] * 1e3,
            'k--',
            label='desired',
        )
        ax.set_xlabel('z [mm]')
        ax.set_ylabel('x [mm]')
        ax.set_zlabel('y [mm]')
        ax.legend()
        ax.set_title('case 3: obstacle avoidance (Fig. 7 analogue)')
        p = out / 'fallahi_table2_case3_3d.png'
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
