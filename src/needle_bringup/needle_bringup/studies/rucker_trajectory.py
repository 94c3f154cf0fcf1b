"""`needle study rucker-trajectory`: Rucker Fig. 3 (eq. 23 spiral) and the eq. (24) helices.

Fig. 3: trajectory tracking law (Rucker eq. 22) with lambda1 = 5 mm/s,
lambda2 = 2 pi rad/s, k_p = 0.5 1/s, boundary layer 1 deg, k = 10 1/m, along the
spiral of eq. (23) for 25 s; the path starts at the tip but 4.6 deg off its
tangent. The paper's simulation is kinematic (inputs applied exactly), so the
robot here is ideal too, and the law runs at a fine period because its gain
inside the 1 deg layer is (lambda2/lambda1)|u1|/epsilon ~ 1e4 1/s.
Reported: error vs time and the desired curvature as a fraction of k; the
paper observes the error growing once that fraction passes about 0.75.

Eq. (24) helices (phantom w = 0.05 rad/s, liver w = 0.03 rad/s, 22 s,
k_p = 2 1/s, epsilon = 10 deg) run with the robot stages in the loop.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from needle_bringup import builders
from needle_bringup.simulate import LoopConfig, run_insertion
from needle_bringup.studies import common
from needle_bringup.studies.fallahi_common import (
    plant_realism,
    plant_with_realism,
    realism_params,
)
from needle_controller.base import Controller
from needle_controller.registry import make_controller
from needle_controller.rucker import error_bound
from needle_planner.paths import RuckerHelix, RuckerSpiral

NAME = 'rucker-trajectory'
HELP = 'Rucker Fig. 3: trajectory tracking along eq. (23), and the eq. (24) helices'

LAMBDA1_MPS = 5e-3
LAMBDA2_RADPS = 2.0 * math.pi
K_FIG3_PER_M = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--duration',
        type=common.positive_float,
        default=25.0,
        help='simulated seconds of the eq. (23) spiral (default 25, as in the paper)',
    )
    parser.add_argument(
        '--dt',
        type=common.positive_float,
        default=1e-4,
        help='control period of the Fig. 3 simulation [s] (default 1e-4)',
    )
    parser.add_argument('--no-helix', action='store_true', help='skip the eq. (24) helices')
    common.add_realism_argument(
        parser,
        "the helices' plant and sensing: 'ideal' (exact pose feedback) or 'lab' (the "
        "set-up's disturbances and Rucker's EM tracker + UKF, as the experiment of Fig. 6, 7). "
        "The Fig. 3 spiral is the paper's ideal-model simulation either way. Default ideal",
    )
    common.add_common_arguments(parser)


def _law(*, epsilon_rad: float, k_p_per_s: float) -> Controller:
    """Rucker's sliding-mode law at this study's speeds (LAMBDA1_MPS, LAMBDA2_RADPS), with the
    boundary layer `epsilon_rad` [rad] of eq. (19) and the insertion gain `k_p_per_s` [1/s] of
    eq. (22)."""
    return make_controller(
        'rucker_smc',
        lambda1_mps=LAMBDA1_MPS,
        lambda2_radps=LAMBDA2_RADPS,
        epsilon_rad=epsilon_rad,
        k_p_per_s=k_p_per_s,
    )


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    rng = np.random.default_rng(args.seed)
    spiral = RuckerSpiral(duration_s=args.duration)
    tissue = builders.make_tissue(None, rng, curvature_per_m=K_FIG3_PER_M, inhomogeneity=0.0)
    plant = builders.make_plant(tissue, ideal_robot=True)
    law = _law(epsilon_rad=math.radians(1.0), k_p_per_s=0.5)
    cfg = LoopConfig(control_period_s=args.dt, duration_s=args.duration, feedback='ground_truth')
    with common.progress(console, 'rucker-trajectory: eq. (23)', 1) as advance:
        r = run_insertion(plant, law, cfg, rng, path=spiral)
        advance()
    err = np.linalg.norm(r.tip_m - r.desired_m, axis=1)
    frac = np.asarray(spiral.curvature(r.t_s)) / K_FIG3_PER_M
    lam_bar = LAMBDA2_RADPS / (K_FIG3_PER_M * LAMBDA1_MPS)
    bound_m = float(error_bound(lam_bar)) / K_FIG3_PER_M
    below = frac < 0.75
    growth = _growth_fraction(err, frac, bound_m)
    spiral_out = {
        'k_per_m': K_FIG3_PER_M,
        'lam_bar': lam_bar,
        'bound_m': bound_m,
        'max_error_below_75pct_mm': float(np.max(err[below]) * 1e3) if np.any(below) else None,
        'max_error_mm': float(np.max(err) * 1e3),
        'final_error_mm': float(err[-1] * 1e3),
        'curvature_fraction_at_growth': growth,
        'initial_misalignment_deg': float(np.degrees(spiral.initial_misalignment_rad())),
        't_s': r.t_s[:: max(1, len(r.t_s) // 2000)].tolist(),
        'error_m': err[:: max(1, len(r.t_s) // 2000)].tolist(),
    }
    helices: list[dict[str, Any]] = []
    if not args.no_helix:
        with common.progress(console, 'rucker-trajectory: eq. (24)', 2) as advance:
            for name, tissue_name, w in (
                ('phantom', 'rucker_phantom', 0.05),
                ('liver', 'rucker_liver', 0.03),
            ):
                hrng = np.random.default_rng([args.seed, int(w * 100)])
                helix = RuckerHelix(w_radps=w)
                plant_p, tracker_p = realism_params(args.realism, tissue_name)
                plant = plant_with_realism(
                    builders.make_tissue(tissue_name, hrng),
                    plant_realism(plant_p, 0.25),
                    np.random.default_rng([args.seed, int(w * 100), 1]),
                )
                lab = args.realism == 'lab'
                law = _law(epsilon_rad=math.radians(10.0), k_p_per_s=2.0)
                hr = run_insertion(
                    plant,
                    law,
                    LoopConfig(
                        control_period_s=0.01,
                        duration_s=helix.s_range[1],
                        feedback='em' if lab else 'ground_truth',
                        curvature_estimate_per_m=builders.preset_curvature(tissue_name),
                        tracker_params=tracker_p if lab else {},
                        em_field_seed=args.seed,
                    ),
                    hrng,
                    path=helix,
                )
                herr = np.linalg.norm(hr.tip_m - hr.desired_m, axis=1)
                # Fig. 7 plots the sensed error: the filtered estimate against the path
                assert hr.desired_measured_m is not None  # run_insertion fills it
                merr = np.linalg.norm(hr.estimate_m - hr.desired_measured_m, axis=1)
                k = builders.preset_curvature(tissue_name)
                helices.append(
                    {
                        'tissue': name,
                        'w_radps': w,
                        'max_path_curvature_fraction': float(
                            max(helix.curvature(t) for t in np.linspace(*helix.s_range, 200)) / k
                        ),
                        'mean_error_mm': float(np.mean(herr) * 1e3),
                        'final_error_mm': float(herr[-1] * 1e3),
                        'max_error_mm': float(np.max(herr) * 1e3),
                        'measured_mean_error_mm': float(np.mean(merr) * 1e3),
                        'measured_max_error_mm': float(np.max(merr) * 1e3),
                        'feedback': 'em' if lab else 'ground_truth',
                    }
                )
                advance()
    table = Table(title='Rucker Fig. 3 (eq. 23 spiral, k = 10 1/m), simulation')
    table.add_column('quantity')
    table.add_column('paper', justify='right')
    table.add_column('ours', justify='right')
    table.add_row(
        'initial misalignment [deg]', '4.6', f'{spiral_out["initial_misalignment_deg"]:.2f}'
    )
    table.add_row('stationary bound beta_1/k [mm]', '-', f'{bound_m * 1e3:.3f}')
    mb = spiral_out['max_error_below_75pct_mm']
    table.add_row(
        'max error while k_d < 0.75 k [mm]', '~ bound', '-' if mb is None else f'{mb:.3f}'
    )
    table.add_row(
        'k_d / k where the error starts to grow',
        '~ 0.75',
        '-' if growth is None else f'{growth:.2f}',
    )
    table.add_row('final error [mm]', 'diverges', f'{spiral_out["final_error_mm"]:.1f}')
    console.print(table)
    if helices:
        ht = Table(title='Rucker eq. (24) helices (robot in the loop), simulation')
        for col in (
            'tissue',
            'max k_d / k (paper)',
            'max k_d / k',
            'mean |e| [mm]',
            'max |e| [mm]',
            'measured mean |e| [mm]',
        ):
            ht.add_column(col, justify='right')
        paper_frac = {'phantom': '0.46', 'liver': '0.95'}
        for h in helices:
            ht.add_row(
                h['tissue'],
                paper_frac[h['tissue']],
                f'{h["max_path_curvature_fraction"]:.2f}',
                f'{h["mean_error_mm"]:.2f}',
                f'{h["max_error_mm"]:.2f}',
                f'{h["measured_mean_error_mm"]:.2f}',
            )
        console.print(ht)
    out = {
        'study': NAME,
        'seed': args.seed,
        'realism': args.realism,
        'spiral': spiral_out,
        'helices': helices,
    }
    return common.finish(
        args, console, NAME, out, lambda folder: [_plot(r.t_s, err, frac, bound_m, folder)]
    )


def _growth_fraction(err, frac, bound_m) -> float | None:
    """Desired-curvature fraction at which the error first exceeds 3x the bound for good.

    'For good' = it never comes back below afterwards: the divergence of Fig. 3,
    not the initial transient of the 4.6 deg misalignment.
    """
    above = err > 3.0 * bound_m
    if not above[-1]:
        return None
    idx = len(above) - int(np.argmax(~above[::-1]))  # first index of the final run above
    return float(frac[min(idx, len(frac) - 1)])


def _plot(t, err, frac, bound_m, folder):
    plt = common.plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a1.semilogy(t, np.maximum(err, 1e-9) * 1e3, label='|e| (simulation)')
    a1.axhline(bound_m * 1e3, color='r', ls='--', label=r'stationary bound $\beta_1/k$')
    a1.set_ylabel('tracking error [mm]')
    a1.legend()
    a1.grid(alpha=0.3, which='both')
    a2.plot(t, frac)
    a2.axhline(0.75, color='k', ls=':', label='0.75')
    a2.axhline(1.0, color='r', ls=':', label='1.0')
    a2.set_ylabel('desired curvature / k')
    a2.set_xlabel('time [s]')
    a2.legend()
    a2.grid(alpha=0.3)
    fig.suptitle('Rucker Fig. 3 analogue (eq. 23, k = 10 1/m)')
    fig.tight_layout()
    p = folder / 'rucker_trajectory.png'
    fig.savefig(p, dpi=120)
    plt.close(fig)
    return p
