"""`needle study fallahi-averaging`: which regime Fallahi's PWM sliding-mode law runs in.

Fallahi's "model averaging" replaces each two-mode subsystem by its PWM time average (eq. (4),
(8)): x'' = b_x u_x, y'' = f_y + b_y u_y with u = (2 d - 1) ubar (eq. (5), (9)), and designs the
sliding-mode law for that average. The construction means something only when the law asks
for intermediate duties, 0 < d < 1, and the PWM period is short against the dynamics. For two
gains, the paper's eta = 0.5 mm/s^2 and one inside the reaching condition's authority
(eta = 0.3 k_lo v^2 cos(beta*) ubar: 30 % of the worst-case authority, the rest left to the
equivalent control and the uncertainty), and PWM periods 0.25 .. 4 s, this study reports:

* saturated_fraction: control ticks (per axis) with |u_i| = ubar_i (the law saturated);
  ticks and periods that start with no error at all (S = 0 exactly, the exact entry of the
  first tick: sgn(0) = 0 and d = 1/2) are counted apart (``periods_at_rest``);
* intermediate_duty_fraction: PWM periods (per axis) whose latched duty has 0 < d < 1;
* max_switched_vs_averaged_mm: the largest lateral distance between the switched plant
  (the exact needle kinematics driven mode by mode) and the averaged model (4)/(8) closed with
  the same law, at equal times;
* mae_mm (true, the mean of x and y), total_rotation_deg of the switched runs.

Case 1 of Table 2 (tissue 1, straight 140 mm at 2 mm/s, k in the paper's band, 0.5 deg entry
tilt), exact pose feedback so that only the averaging differs, control every 5 ms so that even
the 0.25 s period has 50 ticks; the robot rotates instantly between modes (the paper assumes
fast rotations, F:L91; ``--robot stages`` uses the rotation stage instead).

The averaged model is Fallahi eq. (1) with the mode-dependent terms replaced by their PWM
averages (sin gamma* -> u_x, cos gamma* -> u_y in eq. (1d), (1e): eq. (2b), (6b)), integrated
with RK4 in the same tissue (k at the tip depth).
"""

from __future__ import annotations

import argparse
import itertools
import math
import warnings
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from needle_bringup import builders
from needle_bringup.simulate import LoopConfig, run_insertion
from needle_bringup.studies import common
from needle_bringup.studies.fallahi_common import (
    DEPTH_M,
    INSERTION_SPEED_MPS,
    K_BOUNDS_PER_M,
    FallahiTrial,
    plant_realism,
    plant_with_realism,
    realism_params,
)
from needle_controller.base import ControllerInput, JointReading, TipEstimate
from needle_controller.fallahi import FallahiGains, FallahiSMC, ReachingConditionWarning

NAME = 'fallahi-averaging'
HELP = "Fallahi's PWM law: saturated or averaged regime, for two gains and five PWM periods"

PERIODS_S = (0.25, 0.5, 1.0, 2.0, 4.0)
CONTROL_PERIOD_S = 0.005
ALPHA_STAR = BETA_STAR = 0.2
OMEGA = 0.1
PAPER_ETA = 5e-4  # Fallahi 4.2: eta = 0.5 mm/s^2
UBAR = math.sin(math.atan(1.0))  # |tan gamma*| = 1


def in_authority_eta() -> float:
    """eta = 0.3 k_lo v^2 cos(beta*) ubar [m/s^2] (the smallest b_x times 30 %)."""
    return 0.3 * K_BOUNDS_PER_M[0] * INSERTION_SPEED_MPS**2 * math.cos(BETA_STAR) * UBAR


GAINS = {'paper': PAPER_ETA, 'in_authority': in_authority_eta()}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--periods',
        default=','.join(f'{p:g}' for p in PERIODS_S),
        help='PWM periods [s], comma-separated (default 0.25,0.5,1,2,4)',
    )
    parser.add_argument(
        '--depth-mm',
        type=common.positive_float,
        default=DEPTH_M * 1e3,
        help='insertion depth [mm] (default 140, as the paper)',
    )
    parser.add_argument(
        '--robot',
        choices=('instant', 'stages'),
        default='instant',
        help="instant rotations (the paper's assumption, default) or the rotation stage",
    )
    common.add_workers_argument(parser)
    common.add_realism_argument(parser)
    common.add_common_arguments(parser)


def _periods(text: str) -> list[float]:
    try:
        out = [float(v) for v in text.split(',')]
    except ValueError:
        raise ValueError(f'--periods expects numbers [s], got {text!r}') from None
    if not out or any(not (math.isfinite(v) and 0.01 <= v <= 60.0) for v in out):
        raise ValueError(f'--periods must be numbers in [0.01, 60] s, got {text!r}')
    return out


def law_params(eta: float, period_s: float, depth_m: float) -> dict[str, Any]:
    return {
        'k_lo_per_m': K_BOUNDS_PER_M[0],
        'k_hi_per_m': K_BOUNDS_PER_M[1],
        'insertion_speed_mps': INSERTION_SPEED_MPS,
        'alpha_star_rad': ALPHA_STAR,
        'beta_star_rad': BETA_STAR,
        'tan_gamma_abs': 1.0,
        'omega_per_s': OMEGA,
        'eta_mps2': eta,
        'pwm_period_s': period_s,
        'target_depth_m': depth_m,
    }


def averaged_run(tissue, alpha0: float, beta0: float, law: FallahiSMC, depth_m: float, dt: float):
    """The averaged model (4)/(8) closed with ``law``: times (n,), positions (n, 3)."""
    v = INSERTION_SPEED_MPS

    def rates(q, ux, uy):
        _x, _y, z, a, b = q
        k = tissue.curvature(max(z, 0.0))
        cb = math.cos(b)
        return np.array(
            [
                v * math.sin(b),  # Fallahi eq. (1a)
                -v * cb * math.sin(a),  # eq. (1b)
                v * math.cos(a) * cb,  # eq. (1c)
                k * v * uy / cb,  # eq. (1d) with cos(gamma*) averaged: eq. (6b)
                k * v * ux,  # eq. (1e) with sin(gamma*) averaged: eq. (2b)
            ]
        )

    q = np.array([0.0, 0.0, 0.0, alpha0, beta0])
    t = 0.0
    ts, ps = [], []
    n_max = math.ceil(1.3 * depth_m / v / dt)
    law.reset(0.0, JointReading(0.0, 0.0))
    for _ in range(n_max):
        d = rates(q, 0.0, 0.0)
        vel = np.array([d[0], d[1], d[2]])
        est = TipEstimate(q[:3].copy(), vel, None, t)
        cmd = law.update(ControllerInput(t, est, JointReading(0.0, 0.0), None, None))
        ux, uy = float(cmd.state['u_x']), float(cmd.state['u_y'])
        ts.append(t)
        ps.append(q[:3].copy())
        if q[2] >= depth_m:
            break
        # u_x, u_y act on the averaged subsystems (the duty cycles of eq. (10) are their image)
        k1 = rates(q, ux, uy)
        k2 = rates(q + 0.5 * dt * k1, ux, uy)
        k3 = rates(q + 0.5 * dt * k2, ux, uy)
        k4 = rates(q + dt * k3, ux, uy)
        q = q + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
    return np.asarray(ts), np.asarray(ps)


def one_run(job: tuple, seed: int) -> dict[str, Any]:
    with warnings.catch_warnings():  # the study reports the reaching condition itself, once
        warnings.simplefilter('ignore', ReachingConditionWarning)
        return _one_run(job, seed)


def _one_run(job: tuple, seed: int) -> dict[str, Any]:
    gain, eta, period_s, depth_m, robot, realism = job
    rng = np.random.default_rng([seed, 1, 0])  # case 1, trial 0: the same needle for every run
    trial = FallahiTrial(realism=realism)
    tissue = builders.make_tissue(trial.tissue, rng, inhomogeneity=trial.inhomogeneity)
    alpha0, beta0 = (float(v) for v in rng.normal(0.0, trial.misalignment_sigma_rad, size=2))
    plant_p, _ = realism_params(realism, trial.tissue)  # exact pose feedback: no sensor
    real = plant_realism(plant_p, depth_m)
    plant = plant_with_realism(
        tissue,
        real,
        np.random.default_rng([seed, 1, 0, 1]),
        alpha0_rad=alpha0,
        beta0_rad=beta0,
        ideal_robot=robot == 'instant' and real.is_ideal,
    )
    law = FallahiSMC(**law_params(eta, period_s, depth_m))
    cfg = LoopConfig(
        control_period_s=CONTROL_PERIOD_S,
        duration_s=1.3 * depth_m / INSERTION_SPEED_MPS,
        feedback='ground_truth',
        depth_end_m=depth_m,
    )
    r = run_insertion(plant, law, cfg, rng)
    g = law.gains
    ux = np.array([s['u_x'] for s in r.states])
    uy = np.array([s['u_y'] for s in r.states])
    # a tick with no error at all (S = 0 exactly: the exact entry) asks for nothing
    mx = np.array([s['S_x'] != 0.0 for s in r.states])
    my = np.array([s['S_y'] != 0.0 for s in r.states])
    sat = 0.5 * (
        np.mean(np.abs(ux[mx]) >= g.ubar_x * (1 - 1e-9))
        + np.mean(np.abs(uy[my]) >= g.ubar_y * (1 - 1e-9))
    )
    period = np.array([s['period_index'] for s in r.states])
    starts = np.flatnonzero(np.diff(period, prepend=-1.0) != 0.0)
    # a period latched with no error at all (S = 0 exactly: sgn(0) = 0, d = 1/2; the first
    # one, from the exact entry) says nothing about the regime: counted apart
    at_rest = [i for i in starts if r.states[i]['S_x'] == 0.0 and r.states[i]['S_y'] == 0.0]
    used = [i for i in starts if i not in at_rest]
    dx = np.array([r.states[i]['d_x'] for i in used])
    dy = np.array([r.states[i]['d_y'] for i in used])
    inter = 0.5 * (np.mean((dx > 0.0) & (dx < 1.0)) + np.mean((dy > 0.0) & (dy < 1.0)))
    # the averaged model with the same law (a fresh instance), the same tissue and tilt
    ta, pa = averaged_run(
        tissue,
        alpha0,
        beta0,
        FallahiSMC(**law_params(eta, period_s, depth_m)),
        depth_m,
        CONTROL_PERIOD_S,
    )
    n = min(len(ta), len(r.t_s))
    dev = np.hypot(*(r.tip_m[:n, :2] - pa[:n, :2]).T)
    return {
        'gain': gain,
        'eta_mps2': eta,
        'pwm_period_s': period_s,
        'saturated_fraction': float(sat),
        'intermediate_duty_fraction': float(inter),
        'pwm_periods': len(used),
        'periods_at_rest': len(at_rest),
        'max_switched_vs_averaged_mm': float(np.max(dev) * 1e3),
        'mae_mm': float(0.5 * (r.metrics.x.mae_mm + r.metrics.y.mae_mm)),
        'mae_x_mm': r.metrics.x.mae_mm,
        'mae_y_mm': r.metrics.y.mae_mm,
        'averaged_mae_mm': float(np.mean(np.abs(pa[:, :2])) * 1e3),
        'total_rotation_deg': math.degrees(r.metrics.total_rotation_rad),
        'reaching_warning': law.reaching_warning,
    }


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    periods = _periods(args.periods)
    depth = args.depth_mm * 1e-3
    jobs = [
        (gain, eta, T, depth, args.robot, args.realism)
        for gain, eta in GAINS.items()
        for T in periods
    ]
    runs: list[dict[str, Any]] = []
    with (
        common.executor(args) as ex,
        common.progress(console, 'fallahi-averaging', len(jobs)) as advance,
    ):
        for _job, row in common.parallel_map(
            one_run, jobs, seed=args.seed, executor=ex, advance=advance
        ):
            runs.append(row)
    common.report_reruns(console, ex)
    for gain in GAINS:
        rows = sorted((r for r in runs if r['gain'] == gain), key=lambda r: r['pwm_period_s'])
        for a, b in itertools.pairwise(rows):
            if b['pwm_period_s'] == 2.0 * a['pwm_period_s'] and b['max_switched_vs_averaged_mm']:
                # how much the deviation falls when the period is halved (from b to a)
                a['deviation_fall_per_halving'] = 1.0 - (
                    a['max_switched_vs_averaged_mm'] / b['max_switched_vs_averaged_mm']
                )
    reaching = sorted({r['reaching_warning'] for r in runs if r['reaching_warning']})
    gains_info = {}
    g = FallahiGains.from_bounds(
        K_BOUNDS_PER_M[0], K_BOUNDS_PER_M[1], INSERTION_SPEED_MPS, ALPHA_STAR, BETA_STAR
    )
    eta_x, eta_y = g.reaching_eta_max()
    gains_info = {'reaching_eta_max_mps2': {'x': eta_x, 'y': eta_y}, **dict(GAINS)}
    out = {
        'study': NAME,
        'seed': args.seed,
        'realism': args.realism,
        'robot': args.robot,
        'control_period_s': CONTROL_PERIOD_S,
        'gains': gains_info,
        'runs': runs,
        'warnings': reaching,
    }
    _print(console, out)
    return common.finish(args, console, NAME, out, lambda folder: _plot(runs, folder))


def _print(console: Console, out: dict[str, Any]) -> None:
    table = Table(title='Fallahi PWM-SMC: saturated or averaged? (case 1, exact pose feedback)')
    for col in (
        'gain',
        'eta [mm/s^2]',
        'T [s]',
        'saturated',
        '0<d<1',
        'switched vs averaged [mm]',
        'fall per halving',
        'MAE [mm]',
        'rotation [deg]',
    ):
        table.add_column(col, justify='right' if col != 'gain' else 'left')
    for r in sorted(out['runs'], key=lambda r: (r['gain'], r['pwm_period_s'])):
        fall = r.get('deviation_fall_per_halving')
        table.add_row(
            r['gain'],
            f'{r["eta_mps2"] * 1e3:.2g}',
            f'{r["pwm_period_s"]:g}',
            f'{100 * r["saturated_fraction"]:.0f} %',
            f'{100 * r["intermediate_duty_fraction"]:.0f} %',
            f'{r["max_switched_vs_averaged_mm"]:.3f}',
            '' if fall is None else f'{100 * fall:.0f} %',
            f'{r["mae_mm"]:.3f}',
            f'{r["total_rotation_deg"]:.0f}',
        )
    console.print(table)
    eta = out['gains']['reaching_eta_max_mps2']
    console.print(
        f'reaching condition (Thm 3.1 / 3.2 with |u| <= ubar): eta <= {eta["x"] * 1e3:.2g} '
        f'mm/s^2 (x), {eta["y"] * 1e3:.2g} mm/s^2 (y); the paper uses 0.5 mm/s^2'
    )
    for w in out['warnings']:
        console.print(f'warning: {w}', style='yellow')


def _plot(runs: list[dict[str, Any]], folder) -> list:
    plt = common.plt()
    fig, axes = plt.subplots(1, 3, figsize=(13, 4))
    for gain, style in (('paper', 'o-'), ('in_authority', 's-')):
        rows = sorted((r for r in runs if r['gain'] == gain), key=lambda r: r['pwm_period_s'])
        T = [r['pwm_period_s'] for r in rows]
        axes[0].semilogx(
            T, [100 * r['intermediate_duty_fraction'] for r in rows], style, label=gain
        )
        axes[1].loglog(T, [r['max_switched_vs_averaged_mm'] for r in rows], style, label=gain)
        axes[2].semilogx(T, [r['mae_mm'] for r in rows], style, label=gain)
    axes[0].set_ylabel('PWM periods with 0 < d < 1 [%]')
    axes[1].set_ylabel('max |switched - averaged| [mm]')
    axes[2].set_ylabel('MAE (true) [mm]')
    for ax in axes:
        ax.set_xlabel('PWM period [s]')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    p = folder / 'fallahi_averaging.png'
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return [p]
