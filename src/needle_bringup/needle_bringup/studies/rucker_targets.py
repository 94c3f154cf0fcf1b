"""`needle study rucker-targets`: Rucker Tables I-III, target hitting in simulation.

Table I: nine phantom targets (radius of curvature 12.8 cm), Table II: five
ex vivo liver targets (40 cm), both with the boundary-layer law (Rucker eq. 19),
lambda1 = 5 mm/s, lambda2 = 2 pi rad/s, epsilon = 10 deg, insertion stopped when
e_z <= 0. Table III: phantom targets that move during insertion (tissue pushed
near the target) by 9.1, 6.5, 11.3 and 10.3 mm; the law sees the moving
target at every update. The robot's stages (PID, speed and acceleration
limits) are in the loop. Sensing (--feedback): em (default, as the paper: a
5-DOF EM tracker, 0.4 mm / 0.2 deg noise per axis, and a UKF on the unicycle
model with the fitted curvature), ultrasound (generated frames, detection and
the same UKF on position fixes), or ground_truth.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from needle_bringup import builders
from needle_bringup.simulate import Feedback, InsertionResult, LoopConfig, run_insertion
from needle_bringup.studies import common
from needle_bringup.studies.fallahi_common import realism_params, rig_plant
from needle_controller.registry import make_controller
from needle_planner import reachability as reach

NAME = 'rucker-targets'
HELP = 'Rucker Tables I-III: phantom, liver and moving targets with the sliding-mode law'

LAMBDA1_MPS = 5e-3
LAMBDA2_RADPS = 2.0 * math.pi
EPSILON_RAD = math.radians(10.0)
CONTROL_PERIOD_S = 0.01
# Table III: the paper does not list the (moving) targets' nominal positions; a
# reachable target at the phantom depth is used for all four runs.
DEFORMATION_TARGET_M = np.array([0.0, 0.01, 0.085])
# Rucker IX-B: "tip errors (between desired point and the filtered position) at the end of each
# experiment": read after the stages have stopped (at most this long after done).
SETTLE_S = 1.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--inhomogeneity',
        type=float,
        default=0.05,
        help='relative depth-wise curvature variation of the tissue (default 0.05)',
    )
    parser.add_argument(
        '--tables',
        default='1,2,3',
        help='which tables to run, comma-separated from 1,2,3 (default all)',
    )
    common.add_targets_argument(parser, 'each table')
    common.add_workers_argument(parser)
    common.add_feedback_argument(parser, 'em')
    common.add_realism_argument(parser)
    common.add_common_arguments(parser)


def hit_target(
    tissue_name: str,
    target_m: np.ndarray,
    rng: np.random.Generator,
    *,
    inhomogeneity: float,
    motion=None,
    feedback: Feedback = 'em',
    realism: str = 'ideal',
    realism_rng: np.random.Generator | None = None,
    em_field_seed: int | None = None,
    overrides: dict | None = None,
) -> InsertionResult:
    tissue = builders.make_tissue(tissue_name, rng, inhomogeneity=inhomogeneity, motion=motion)
    plant_p, tracker_p = realism_params(realism, tissue_name, overrides)
    depth = float(target_m[2])
    plant = rig_plant(tissue, plant_p, depth, realism_rng)
    controller = make_controller(
        'rucker_smc',
        lambda1_mps=LAMBDA1_MPS,
        lambda2_radps=LAMBDA2_RADPS,
        epsilon_rad=EPSILON_RAD,
    )
    cfg = LoopConfig(
        control_period_s=CONTROL_PERIOD_S,
        duration_s=3.0 * depth / LAMBDA1_MPS,
        feedback=feedback,
        # Rucker's law needs the full pose: with ultrasound the UKF runs on the fixes too.
        orientation=feedback == 'ultrasound',
        # Rucker §IX-A: the filter's curvature came from a fit to a straight insertion.
        curvature_estimate_per_m=builders.preset_curvature(tissue_name),
        tracker_params=tracker_p if feedback == 'em' else {},
        em_field_seed=em_field_seed,
        settle_s=SETTLE_S,
    )
    return run_insertion(plant, controller, cfg, rng, target_m=target_m)


def run_target(args, tissue: str, target, table_no: int, i: int, *, motion=None, overrides=None):
    """One target of the study with its seeds: trial [seed, table, i], realism [..., 1]; the
    EM's static error field is the set-up's (the study seed)."""
    return hit_target(
        tissue,
        target,
        np.random.default_rng([args.seed, table_no, i]),
        inhomogeneity=args.inhomogeneity,
        motion=motion,
        feedback=args.feedback,
        realism=args.realism,
        realism_rng=np.random.default_rng([args.seed, table_no, i, 1]),
        em_field_seed=args.seed,
        overrides=overrides,
    )


def target_trial(job: tuple, seed: int) -> InsertionResult:
    """One target as an executor's trial: (table key, (inhomogeneity, feedback, realism),
    tissue, target [m], table, index, motion) and the study seed."""
    _key, (inhomogeneity, feedback, realism), tissue, target, table_no, i, motion = job
    ns = argparse.Namespace(
        seed=seed, inhomogeneity=inhomogeneity, feedback=feedback, realism=realism
    )
    return run_target(ns, tissue, np.asarray(target, dtype=float), table_no, i, motion=motion)


def target_row(r: InsertionResult) -> dict[str, Any]:
    """Per-target JSON: the true and the filtered error once the stages stopped."""
    target = r.desired_m[-1]
    at_done = float(np.linalg.norm(r.tip_m[-1] - target) * 1e3)
    return {
        'tip_error_mm': r.metrics.final_error_mm,  # true, at rest
        'filtered_error_mm': r.metrics.final_measured_error_mm,  # the paper's metric
        'tip_error_at_done_mm': at_done,
        'rest_s': r.rest_s,
        'total_rotation_rad': r.metrics.total_rotation_rad,
        'end_reason': r.end_reason,
    }


def summary(out: dict[str, Any]) -> dict[str, Any]:
    """Means per table (true and filtered) and the factor-2 check against the paper."""
    res: dict[str, Any] = {}
    for key, paper_mean in (('phantom', 0.46), ('liver', 0.40)):
        rows = out[key]
        if not rows:
            continue
        filt = float(np.mean([r['filtered_error_mm'] for r in rows]))
        res[key] = {
            'mean_tip_error_mm': float(np.mean([r['tip_error_mm'] for r in rows])),
            'mean_filtered_error_mm': filt,
            'paper_mean_mm': paper_mean,
            'filtered_within_2x': bool(paper_mean / 2.0 <= filt <= 2.0 * paper_mean),
        }
    return res


def _tables(text: str) -> set[int]:
    try:
        chosen = {int(v) for v in text.split(',')}
    except ValueError:
        raise ValueError(f'--tables expects numbers from 1,2,3, got {text!r}') from None
    if not chosen or not chosen <= {1, 2, 3}:
        raise ValueError(f'--tables expects numbers from 1,2,3, got {text!r}')
    return chosen


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    if not 0.0 <= args.inhomogeneity < 0.5:
        raise ValueError(f'--inhomogeneity must be in [0, 0.5), got {args.inhomogeneity}')
    tables = _tables(args.tables)
    phantom = list(
        zip(reach.RUCKER_PHANTOM_TARGETS_MM, reach.RUCKER_PHANTOM_TIP_ERRORS_MM, strict=True)
    )
    liver = list(zip(reach.RUCKER_LIVER_TARGETS_MM, reach.RUCKER_LIVER_TIP_ERRORS_MM, strict=True))
    profiles = builders.deformation_cases()
    n = getattr(args, 'targets', None)
    if n is not None:
        phantom, liver, profiles = phantom[:n], liver[:n], profiles[:n]
    total = (len(phantom) if 1 in tables else 0) + (len(liver) if 2 in tables else 0)
    total += len(profiles) if 3 in tables else 0
    out: dict[str, Any] = {
        'feedback': args.feedback,
        'realism': args.realism,
        'study': NAME,
        'seed': args.seed,
        'phantom': [],
        'liver': [],
        'deformation': [],
    }
    runs: dict[str, list[InsertionResult]] = {'phantom': [], 'liver': [], 'deformation': []}
    setup = (args.inhomogeneity, args.feedback, args.realism)
    jobs: list[tuple] = []
    for key, table_no, tissue, targets in (
        ('phantom', 1, 'rucker_phantom', phantom),
        ('liver', 2, 'rucker_liver', liver),
    ):
        if table_no in tables:
            jobs += [
                (key, setup, tissue, tuple(np.asarray(t, dtype=float) * 1e-3), table_no, i, None)
                for i, (t, _) in enumerate(targets)
            ]
    if 3 in tables:
        jobs += [
            ('deformation', setup, 'rucker_phantom', tuple(DEFORMATION_TARGET_M), 3, i, c.motion)
            for i, c in enumerate(profiles)
        ]
    with (
        common.executor(args) as ex,
        common.progress(console, 'rucker-targets', total) as advance,
    ):
        results = list(
            common.parallel_map(target_trial, jobs, seed=args.seed, executor=ex, advance=advance)
        )
    common.report_reruns(console, ex)
    papers = {'phantom': phantom, 'liver': liver}
    for job, r in results:
        key, i = job[0], job[5]
        runs[key].append(r)
        if key != 'deformation':
            target_mm, paper_err = papers[key][i]
            out[key].append({'target_mm': [float(v) for v in target_mm], **target_row(r)})
            out[key][-1]['paper_tip_error_mm'] = paper_err
            continue
        case = profiles[i]
        moved = float(np.linalg.norm(r.desired_m[-1] - DEFORMATION_TARGET_M) * 1e3)
        out['deformation'].append(
            {
                'target_displacement_mm': moved,
                'paper_target_displacement_mm': case.target_displacement_m * 1e3,
                **target_row(r),
                'paper_tip_error_mm': case.paper_tip_error_m * 1e3,
            }
        )
    out['summary'] = summary(out)
    _print(console, out)
    return common.finish(args, console, NAME, out, lambda folder: _plot(runs, folder))


def _print(console: Console, out: dict[str, Any]) -> None:
    for key, title in (('phantom', 'Table I: phantom'), ('liver', 'Table II: ex vivo liver')):
        rows = out[key]
        if not rows:
            continue
        table = Table(title=f'Rucker {title}, tip error at rest [mm] (realism {out["realism"]})')
        table.add_column('#', justify='right')
        table.add_column('target [mm]')
        table.add_column('paper (filtered)', justify='right')
        table.add_column('ours filtered', justify='right')
        table.add_column('ours true', justify='right')
        for i, row in enumerate(rows, 1):
            t = row['target_mm']
            table.add_row(
                str(i),
                f'[{t[0]:g} {t[1]:g} {t[2]:g}]',
                f'{row["paper_tip_error_mm"]:.1f}',
                f'{row["filtered_error_mm"]:.2f}',
                f'{row["tip_error_mm"]:.2f}',
            )
        table.add_row(
            'mean',
            '',
            f'{np.mean([r["paper_tip_error_mm"] for r in rows]):.2f}',
            f'{np.mean([r["filtered_error_mm"] for r in rows]):.2f}',
            f'{np.mean([r["tip_error_mm"] for r in rows]):.2f}',
        )
        console.print(table)
    rows = out['deformation']
    if rows:
        table = Table(title='Rucker Table III: moving targets [mm]')
        for col in ('#', 'target moved by', 'tip error paper', 'ours filtered', 'ours true'):
            table.add_column(col, justify='right')
        for i, row in enumerate(rows, 1):
            table.add_row(
                str(i),
                f'{row["target_displacement_mm"]:.1f}',
                f'{row["paper_tip_error_mm"]:.1f}',
                f'{row["filtered_error_mm"]:.2f}',
                f'{row["tip_error_mm"]:.2f}',
            )
        console.print(table)


def _plot(runs: dict[str, list[InsertionResult]], folder) -> list:
    plt = common.plt()
    paths = []
    for key, results in runs.items():
        if not results:
            continue
        fig = plt.figure(figsize=(6.5, 5.5))
        ax = fig.add_subplot(projection='3d')
        for r in results:
            ax.plot(r.tip_m[:, 0] * 1e3, r.tip_m[:, 1] * 1e3, r.tip_m[:, 2] * 1e3, lw=1)
            tgt = r.desired_m
            ax.plot(tgt[:, 0] * 1e3, tgt[:, 1] * 1e3, tgt[:, 2] * 1e3, 'k-', lw=0.8)
            ax.scatter(*(tgt[-1] * 1e3), color='r', s=20)
        ax.set_xlabel('x [mm]')
        ax.set_ylabel('y [mm]')
        ax.set_zlabel('z [mm]')
        ax.set_title(f'Rucker {key} targets (Fig. 5 / 8 analogue)')
        p = folder / f'rucker_targets_{key}.png'
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths
