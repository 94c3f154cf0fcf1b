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
import math
import warnings
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from needle_bringup.metrics import pool
from needle_bringup.studies import common
from needle_bringup.studies.fallahi_common import FallahiTrial, run_trial
from needle_controller.fallahi import FallahiGains, ReachingConditionWarning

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
    common.add_trials_argument(parser)
    common.add_workers_argument(parser)
    common.add_controller_argument(parser)
    common.add_feedback_argument(parser, 'kf')
    common.add_realism_argument(parser)
    common.add_common_arguments(parser)


def _one_trial(job: tuple, seed: int):
    with warnings.catch_warnings():  # the study prints the reaching condition once itself
        warnings.simplefilter('ignore', ReachingConditionWarning)
        return _trial(job, seed)


def reaching_warning() -> str | None:
    """Why the paper's gains cannot meet the reaching condition (Fallahi Thm 3.1 / 3.2)."""
    g = FallahiGains.from_bounds(2.4, 2.7, 2e-3, 0.2, 0.2, 1.0, 0.1, 5e-4)
    return g.reaching_condition()


def _trial(job: tuple, seed: int):
    case, tissue, scenario, trial, feedback, realism, overrides, *law = job
    rng = np.random.default_rng([seed, case, trial])
    trial_cfg = FallahiTrial(
        tissue=tissue,
        scenario=scenario,
        feedback=feedback,
        realism=realism,
        realism_overrides=overrides,
        controller_type=law[0] if law else 'fallahi_pwm_smc',
    )
    return run_trial(trial_cfg, rng, np.random.default_rng([seed, case, trial, 1]))


def run_cases(
    trials: int,
    seed: int,
    *,
    feedback: str,
    realism: str,
    workers: int = 1,
    overrides: dict | None = None,
    advance=None,
    executor=None,
    controller_type: str = 'fallahi_pwm_smc',
) -> dict[int, list]:
    """case -> the trials' InsertionResults (the study's runs; the ablation reuses it), run
    by `executor` (needle_bringup.executors; default: a pool of `workers` processes)."""
    law = () if controller_type == 'fallahi_pwm_smc' else (controller_type,)
    jobs = [
        (case, tissue, scenario, trial, feedback, realism, overrides or {}, *law)
        for case, tissue, scenario in CASES
        for trial in range(trials)
    ]
    done: dict[tuple[int, int], Any] = {}
    for job, r in common.parallel_map(
        _one_trial, jobs, seed=seed, workers=workers, executor=executor, advance=advance
    ):
        done[(job[0], job[3])] = r
    return {case: [done[(case, t)] for t in range(trials)] for case, _, _ in CASES}


def summarize_case(case: int, results: list) -> dict[str, Any]:
    """Table 2 columns of one case, pooled over its trials: true and measured errors."""
    err = [r.tip_m - r.desired_m for r in results]
    meas = [r.estimate_m - r.desired_measured_m for r in results]
    x = pool([e[:, 0] for e in err])
    y = pool([e[:, 1] for e in err])
    mx = pool([e[:, 0] for e in meas])
    my = pool([e[:, 1] for e in meas])
    # "max targeting error": the largest |e| at the final depth over the trials
    final = np.array([e[-1, :2] for e in err]) * 1e3
    final_m = np.array([e[-1, :2] for e in meas]) * 1e3
    return {
        'case': case,
        'trials': len(results),
        'x': x.as_dict(),
        'y': y.as_dict(),
        'measured': {
            'x': mx.as_dict(),
            'y': my.as_dict(),
            'final_max_mm': {
                'x': float(np.max(np.abs(final_m[:, 0]))),
                'y': float(np.max(np.abs(final_m[:, 1]))),
            },
        },
        'final_max_mm': {
            'x': float(np.max(np.abs(final[:, 0]))),
            'y': float(np.max(np.abs(final[:, 1]))),
        },
        'total_rotation_rad_mean': float(np.mean([r.metrics.total_rotation_rad for r in results])),
        'mode_switches_mean': float(np.mean([r.metrics.mode_switches for r in results])),
        'end_reasons': sorted({r.end_reason for r in results}),
    }


def bias_ratio(axis: dict[str, float]) -> float:
    """Pooled |signed mean| / MAE of one axis (the paper's rows: 0.65-0.96)."""
    return abs(axis['mean_mm']) / axis['mae_mm'] if axis['mae_mm'] > 0 else float('nan')


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    cases_out: list[dict[str, Any]] = []
    with (
        common.executor(args) as ex,
        common.progress(console, 'fallahi-table2: trials', 3 * args.trials) as advance,
    ):
        runs = run_cases(
            args.trials,
            args.seed,
            feedback=args.feedback,
            realism=args.realism,
            executor=ex,
            advance=advance,
            controller_type=args.controller,
        )
    common.report_reruns(console, ex)
    for case, tissue, scenario in CASES:
        results = runs[case]
        out = summarize_case(case, results)
        out.update(
            {
                'tissue': tissue,
                'scenario': scenario,
                'feedback': args.feedback,
                'consistency': consistency(results),
                'sensing': [r.sensing for r in results],
            }
        )
        cases_out.append(out)
    result = {
        'study': NAME,
        'seed': args.seed,
        'feedback': args.feedback,
        'realism': args.realism,
        **({} if args.controller == 'fallahi_pwm_smc' else {'controller_type': args.controller}),
        'cases': cases_out,
        'acceptance': acceptance(cases_out),
        'regime': 'saturated (bang-bang quadrant selection)' if reaching_warning() else 'averaged',
        'reaching_warning': reaching_warning(),
    }
    if args.controller != 'fallahi_pwm_smc':  # the regime is a property of Fallahi's gains
        result['regime'] = result['reaching_warning'] = None
    _print_table(console, cases_out, args.feedback, args.realism, args.controller)
    _print_sensing(console, cases_out)
    if result['reaching_warning']:
        console.print(f'warning: {result["reaching_warning"]}', style='yellow')
    return common.finish(args, console, NAME, result, lambda folder: _plot(runs, folder))


def consistency(results: list, dims: slice = slice(0, 2)) -> dict[str, float]:
    """Mean NEES of the estimate against the true tip (lateral x, y: 2 dof by default) over
    the trials and ticks, with the 95 % band of the average over M trials at one tick
    (chi2(d M) / M) and the fraction of ticks whose trial average lies in it.

    Only for estimates of the tip itself (kf, em feedback): an ultrasound estimate sits at the
    probe plane; `needle study tracking` checks that chain. Empty when not applicable.
    """
    from scipy.stats import chi2

    if any(r.estimate_cov_m2 is None or r.sensing.get('frames') for r in results):
        return {}
    d = dims.stop - dims.start
    errs = [r.estimate_m[:, dims] - r.tip_m[:, dims] for r in results]
    n = min(len(e) for e in errs)
    m = len(errs)
    nees = np.zeros((m, n))
    for i, (e, r) in enumerate(zip(errs, results, strict=True)):
        c = r.estimate_cov_m2[:n, dims, dims]
        ok = np.linalg.det(c) > 0
        sol = np.full((n, d), np.nan)
        sol[ok] = np.linalg.solve(c[ok], e[:n][ok][..., None])[..., 0]
        nees[i] = np.einsum('ti,ti->t', e[:n], sol)
    mc = nees.mean(axis=0)
    mc = mc[np.isfinite(mc)][1:]  # tick 0: the filter's prior at the entry point
    lo, hi = chi2.ppf(0.025, d * m) / m, chi2.ppf(0.975, d * m) / m
    return {
        'mean_nees': float(np.mean(mc)),
        'band_lo': float(lo),
        'band_hi': float(hi),
        'fraction_in_band': float(np.mean((mc >= lo) & (mc <= hi))),
    }


def acceptance(cases_out: list[dict[str, Any]]) -> dict[str, Any]:
    """Issue 11's figures: measured MAE within 1.5x of the paper, and the bias structure."""
    rows = []
    for c in cases_out:
        paper = PAPER_TABLE2_MM[c['case']]
        for ai, axis in enumerate(('x', 'y')):
            mae = c['measured'][axis]['mae_mm']
            ratio = mae / paper[ai][0]
            rows.append(
                {
                    'case': c['case'],
                    'axis': axis,
                    'measured_mae_mm': mae,
                    'paper_mae_mm': paper[ai][0],
                    'ratio': ratio,
                    'within_1_5x': bool(1 / 1.5 <= ratio <= 1.5),
                    'bias_ratio': bias_ratio(c['measured'][axis]),
                    'paper_bias_ratio': math.sqrt(max(paper[ai][2] ** 2 - paper[ai][1] ** 2, 0))
                    / paper[ai][0],
                }
            )
    return {
        'rows': rows,
        'mae_within_1_5x': sum(r['within_1_5x'] for r in rows),
        'bias_ratio_ge_0_6': sum(r['bias_ratio'] >= 0.6 for r in rows),
    }


def _print_table(
    console: Console,
    cases_out: list[dict[str, Any]],
    feedback: str,
    realism: str = 'ideal',
    law: str = 'fallahi_pwm_smc',
) -> None:
    table = Table(
        title=f'Fallahi Table 2 [mm]: paper (experiments) vs ours (simulation, {law}, {feedback} '
        f'feedback, realism {realism}); measured = the filtered estimate, as the paper'
    )
    cols = ('MAE', 'std', 'RMSE', 'max', 'mean', 'final max')
    for col in ('case', 'tissue, path', 'axis', 'source', *cols):
        table.add_column(col, justify='right' if col in cols else 'left')
    for c in cases_out:
        paper = PAPER_TABLE2_MM[c['case']]
        for ai, axis in enumerate(('x', 'y')):
            label = f'{c["tissue"].removeprefix("fallahi_")}, {c["scenario"]}' if ai == 0 else ''
            case = str(c['case']) if ai == 0 else ''
            implied = math.sqrt(max(paper[ai][2] ** 2 - paper[ai][1] ** 2, 0.0))
            table.add_row(
                case,
                label,
                axis,
                'paper',
                *(f'{v:.2f}' for v in paper[ai]),
                f'|{implied:.2f}|',
                f'{paper[ai][3]:.2f}',
            )
            meas = c['measured'][axis]
            table.add_row(
                '',
                '',
                '',
                'measured',
                *(f'{meas[col]:.2f}' for col in _COLS),
                f'{meas["mean_mm"]:+.2f}',
                f'{c["measured"]["final_max_mm"][axis]:.2f}',
            )
            table.add_row(
                '',
                '',
                '',
                'true',
                *(f'{c[axis][col]:.2f}' for col in _COLS),
                f'{c[axis]["mean_mm"]:+.2f}',
                f'{c["final_max_mm"][axis]:.2f}',
                end_section=ai == 1,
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
