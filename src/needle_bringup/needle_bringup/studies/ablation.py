"""`needle study ablation`: what each effect of the lab preset contributes to the papers' errors.

Fallahi Table 2 (3 cases x N trials, kf feedback, both metrics) and Rucker Tables I-II (EM
feedback, the filtered and the true error once the stages stopped) are run with all of
``--realism lab``, then with each effect removed in turn (its parameters set back to the
ideal defaults of the node tables; the other effects stay). An effect that a set-up does not
have (e.g. backlash for Fallahi's direct drive) is not re-run there: its row repeats the
full-lab numbers. The share of an effect is how much removing it lowers the paper's metric
(Fallahi: the mean over the six rows of the measured MAE; Rucker: the mean of the two tables'
mean filtered error), relative to the sum of those drops.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from needle_bringup.realism import LAB
from needle_bringup.studies import common, fallahi_table2, rucker_targets
from needle_planner import reachability as reach
from needle_plant.params import PARAMETERS as PLANT_PARAMETERS
from needle_tracker.params import TRACKER_PARAMETERS

NAME = 'ablation'
HELP = "each lab effect removed in turn: its share of Table 2's and Tables I-II's errors"

#: effect -> the parameters it consists of (node, name)
EFFECTS: dict[str, tuple[tuple[str, str], ...]] = {
    'entry_tilt': (
        ('needle_plant', 'entry_tilt_alpha_rad'),
        ('needle_plant', 'entry_tilt_beta_rad'),
    ),
    'curvature_transient': (('needle_plant', 'curvature_transient_m'),),
    'curvature_spread': (('needle_plant', 'curvature_spread'),),
    'torsion': (
        ('needle_plant', 'torsion_model'),
        ('needle_plant', 'torsion_friction_npm'),
    ),
    'backlash': (('needle_plant', 'rotation_backlash_rad'),),
    'actuation_latency': (('needle_plant', 'actuation_latency_s'),),
    'sensor_latency': (('needle_tracker', 'sensor_latency_s'),),
    'em_clock': (('needle_tracker', 'em_rate_hz'), ('needle_tracker', 'em_latency_s')),
    'em_coil_offset': (
        ('needle_plant', 'em_coil_offset_m'),
        ('needle_tracker', 'em_coil_offset_m'),
    ),
    'em_static_error': (
        ('needle_tracker', 'em_bias_sigma_m'),
        ('needle_tracker', 'em_bias_angle_sigma_rad'),
        ('needle_tracker', 'em_filter_bias_sigma_m'),
    ),
    'em_jitter': (
        ('needle_tracker', 'em_jitter_sigma_m'),
        ('needle_tracker', 'em_jitter_angle_sigma_rad'),
        ('needle_tracker', 'em_filter_sigma_m'),
        ('needle_tracker', 'em_filter_angle_sigma_rad'),
    ),
    'filter_tuning': (
        ('needle_tracker', 'kf_accel_psd_m2ps3'),
        ('needle_tracker', 'ukf_angle_psd_rad2ps'),
    ),
}
_TABLES = {'needle_plant': PLANT_PARAMETERS, 'needle_tracker': TRACKER_PARAMETERS}


def removal(effect: str, setup: str) -> dict[str, dict[str, Any]] | None:
    """node -> {parameter: ideal default} removing `effect` from the lab preset of `setup`;
    None when the set-up's lab preset does not have the effect."""
    names = set(EFFECTS[effect])
    in_lab = [(e.node, e.name) for e in LAB if e.setup == setup and (e.node, e.name) in names]
    if not in_lab:
        return None
    out: dict[str, dict[str, Any]] = {}
    for node, name in EFFECTS[effect]:
        default = _TABLES[node][name][0]
        out.setdefault(node, {})[name] = list(default) if isinstance(default, list) else default
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    common.add_trials_argument(parser)
    common.add_targets_argument(parser, 'Rucker Tables I and II')
    parser.add_argument(
        '--effects',
        default=','.join(EFFECTS),
        help=f'effects to remove, comma-separated (default all: {", ".join(EFFECTS)})',
    )
    common.add_workers_argument(parser)
    common.add_common_arguments(parser)


def _fallahi(args, overrides) -> list[dict[str, Any]]:
    runs = fallahi_table2.run_cases(
        args.trials,
        args.seed,
        feedback='kf',
        realism='lab',
        executor=args.executor,
        overrides=overrides,
    )
    return [fallahi_table2.summarize_case(case, res) for case, res in runs.items()]


def rucker_row(job: tuple, seed: int) -> dict[str, Any]:
    """One Rucker target (table, index, target [mm], overrides, realism) -> its JSON row."""
    table_no, i, target_mm, overrides, realism = job
    ns = argparse.Namespace(seed=seed, inhomogeneity=0.05, feedback='em', realism=realism)
    tissue = 'rucker_phantom' if table_no == 1 else 'rucker_liver'
    r = rucker_targets.run_target(
        ns, tissue, np.asarray(target_mm, dtype=float) * 1e-3, table_no, i, overrides=overrides
    )
    return rucker_targets.target_row(r)


def _rucker(args, overrides) -> dict[str, Any]:
    n = args.targets
    phantom = list(reach.RUCKER_PHANTOM_TARGETS_MM)[:n]
    liver = list(reach.RUCKER_LIVER_TARGETS_MM)[:n]
    jobs = [(1, i, t, overrides, 'lab') for i, t in enumerate(phantom)]
    jobs += [(2, i, t, overrides, 'lab') for i, t in enumerate(liver)]
    out: dict[str, Any] = {'phantom': [], 'liver': [], 'deformation': []}
    for job, row in common.parallel_map(rucker_row, jobs, seed=args.seed, executor=args.executor):
        out['phantom' if job[0] == 1 else 'liver'].append(row)
    return rucker_targets.summary(out)


def fallahi_score(cases: list[dict[str, Any]]) -> float:
    """Mean over the six rows of the measured MAE [mm]."""
    return float(np.mean([c['measured'][a]['mae_mm'] for c in cases for a in ('x', 'y')]))


def rucker_score(summary: dict[str, Any]) -> float:
    """Mean of the tables' mean filtered error [mm]."""
    return float(np.mean([summary[k]['mean_filtered_error_mm'] for k in ('phantom', 'liver')]))


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    effects = common.names_from(args.effects, EFFECTS, '--effects')
    rows: list[dict[str, Any]] = []
    with (
        common.executor(args) as args.executor,
        common.progress(console, 'ablation: lab, then each removed', 1 + len(effects)) as adv,
    ):
        base_f, base_r = _fallahi(args, {}), _rucker(args, {})
        rows.append({'removed': None, 'fallahi': base_f, 'rucker': base_r})
        adv()
        for effect in effects:
            f_over, r_over = removal(effect, 'fallahi'), removal(effect, 'rucker')
            rows.append(
                {
                    'removed': effect,
                    'fallahi': base_f if f_over is None else _fallahi(args, f_over),
                    'rucker': base_r if r_over is None else _rucker(args, r_over),
                    'in_fallahi_lab': f_over is not None,
                    'in_rucker_lab': r_over is not None,
                }
            )
            adv()
    common.report_reruns(console, args.executor)
    f0, r0 = fallahi_score(base_f), rucker_score(base_r)
    for row in rows:
        row['fallahi_score_mm'] = fallahi_score(row['fallahi'])
        row['rucker_score_mm'] = rucker_score(row['rucker'])
        row['fallahi_drop_mm'] = f0 - row['fallahi_score_mm']
        row['rucker_drop_mm'] = r0 - row['rucker_score_mm']
    for key in ('fallahi', 'rucker'):
        total = sum(max(r[f'{key}_drop_mm'], 0.0) for r in rows[1:])
        for r in rows[1:]:
            r[f'{key}_share'] = max(r[f'{key}_drop_mm'], 0.0) / total if total > 0 else 0.0
    out = {
        'study': NAME,
        'seed': args.seed,
        'trials': args.trials,
        'rucker_targets': args.targets,
        'rows': rows,
    }
    _print(console, rows)
    return common.finish(args, console, NAME, out, lambda folder: _plot(rows, folder))


def _print(console: Console, rows: list[dict[str, Any]]) -> None:
    table = Table(
        title='lab preset, each effect removed in turn [mm] (paper: Fallahi 0.33, Rucker 0.43)'
    )
    for col in (
        'removed',
        'Fallahi measured MAE',
        'share',
        'Rucker filtered',
        'share',
        'Rucker true',
    ):
        table.add_column(col, justify='left' if col == 'removed' else 'right')
    for r in rows:
        true = np.mean([r['rucker'][k]['mean_tip_error_mm'] for k in ('phantom', 'liver')])
        table.add_row(
            r['removed'] or '(none: all of lab)',
            f'{r["fallahi_score_mm"]:.3f}',
            '' if r['removed'] is None else f'{100 * r["fallahi_share"]:.0f} %',
            f'{r["rucker_score_mm"]:.3f}',
            '' if r['removed'] is None else f'{100 * r["rucker_share"]:.0f} %',
            f'{true:.3f}',
        )
    console.print(table)


def _plot(rows: list[dict[str, Any]], folder) -> list:
    plt = common.plt()
    effects = [r['removed'] for r in rows[1:]]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), sharey=True)
    y = np.arange(len(effects))
    for ax, key, title in (
        (axes[0], 'fallahi', 'Fallahi Table 2: measured MAE'),
        (axes[1], 'rucker', 'Rucker Tables I-II: filtered error'),
    ):
        ax.barh(y, [100 * r[f'{key}_share'] for r in rows[1:]])
        ax.set_title(title)
        ax.set_xlabel('share of the error the effect adds [%]')
        ax.grid(alpha=0.3, axis='x')
    axes[0].set_yticks(y, effects)
    fig.tight_layout()
    p = folder / 'ablation.png'
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return [p]
