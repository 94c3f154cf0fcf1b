"""`needle study rucker-bound`: Rucker §VI / Fig. 2, the error bound beta_1 checked by simulation.

Each case draws k uniform in [1, 20] 1/m, lambda1 = 1 cm/s, lam_bar uniform in
(1, 100] (lambda2 = lam_bar k lambda1), and a target e = [0, e_y, e_z] with
e_y in [-2/k, 0], e_z in [0, 2/k] outside the torus (Rucker eq. 6), i.e. the
needle starts on the manifold sigma = 0. The ideal sign law (Rucker eq. 5)
drives the model until e_z <= 0 and the error there is compared with
beta_1 / k (Rucker eq. 14, corrected as in DESIGN §5).

"Ideal" is simulated exactly rather than by a fine fixed step: off the manifold
the inputs are constant (u2 = lambda2 sign(sigma)) so the error evolves in
closed form (Rucker eq. 7); when e_x reaches 0 with e_y < 0 the state slides on
sigma = 0, where the equivalent control is u2 = 0 (the drift term of eq. (11)
vanishes with e_x), until the tangent state e_y = 0 starts the next helical
phase. Event times (manifold reached, tangent state, e_z = 0) are found by
bisection on the closed-form solution, so there is no chattering and no
step-size error: what is left is the law itself. All 1000 cases advance
together as numpy arrays.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rich.console import Console
from rich.table import Table

from needle_bringup.errors import StudyError
from needle_bringup.studies import common
from needle_controller.rucker import error_bound, rucker_sign_law_batch
from needle_planner.reachability import torus_margin
from needle_plant.kinematics import error_step

NAME = 'rucker-bound'
HELP = 'Rucker Fig. 2: minimum tip error of the ideal sign law vs the bound beta_1'

LAMBDA1_MPS = 0.01  # Rucker §VI: 1 cm/s
K_RANGE_PER_M = (1.0, 20.0)
LAM_BAR_MAX = 100.0

# Helical phases are advanced in steps of this fraction of the helix period 2 pi / q, small
# enough that e_x cannot cross zero twice inside one step.
_STEP_FRACTION_OF_PERIOD = 0.05
_BISECTIONS = 48  # 2^-48 of a step: far below any length that matters
_HELICAL, _SLIDING, _DONE = 0, 1, 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        '--cases',
        type=common.positive_int,
        default=1000,
        help='number of random insertions (default 1000, as in the paper)',
    )
    common.add_realism_argument(
        parser,
        "only 'ideal': the bound beta_1 is a property of the ideal model (Rucker VII); the "
        'lab disturbances are studied by rucker-targets and ablation',
    )
    common.add_common_arguments(parser)


@dataclass
class BoundCases:
    k_per_m: NDArray[np.float64]
    lam_bar: NDArray[np.float64]
    lambda2_radps: NDArray[np.float64]
    e0_m: NDArray[np.float64]


def draw_cases(n: int, rng: np.random.Generator) -> BoundCases:
    """Random cases as in Rucker §VI (targets outside the torus, on sigma = 0)."""
    k = rng.uniform(*K_RANGE_PER_M, size=n)
    # (1, 100]: 1 itself is excluded because beta_1 is undefined there.
    lam_bar = LAM_BAR_MAX - rng.uniform(0.0, LAM_BAR_MAX - 1.0, size=n)
    e0 = np.zeros((n, 3))
    todo = np.arange(n)
    while todo.size:
        ey = -rng.uniform(0.0, 2.0, size=todo.size) / k[todo]
        ez = rng.uniform(0.0, 2.0, size=todo.size) / k[todo]
        cand = np.stack([np.zeros_like(ey), ey, ez], axis=1)
        ok = torus_margin(cand, k[todo]) >= 0.0
        e0[todo[ok]] = cand[ok]
        todo = todo[~ok]
    return BoundCases(k, lam_bar, lam_bar * k * LAMBDA1_MPS, e0)


def _advance(e, u2, k, dt):
    return error_step(e, LAMBDA1_MPS, u2, k, dt)


def _first_event_fraction(e0, u2, k, dt, event):
    """Smallest fraction f in (0, 1] of the step at which event(e(f dt)) first holds.

    The caller guarantees event(e(dt)) holds and event(e0) does not; bisection on
    the closed-form solution.
    """
    lo = np.zeros_like(dt)
    hi = np.ones_like(dt)
    for _ in range(_BISECTIONS):
        mid = 0.5 * (lo + hi)
        hit = event(_advance(e0, u2, k, mid * dt))
        hi = np.where(hit, mid, hi)
        lo = np.where(hit, lo, mid)
    return hi


def simulate_ideal_sign_law(
    cases: BoundCases, *, max_iterations: int = 200_000, on_progress=None
) -> NDArray[np.float64]:
    """Minimum |e| [m] reached by the ideal sign law in each case (Rucker §VI)."""
    e = cases.e0_m.copy()
    k = cases.k_per_m
    lam2 = cases.lambda2_radps
    n = e.shape[0]
    mode = np.where((e[:, 0] == 0.0) & (e[:, 1] < 0.0), _SLIDING, _HELICAL)
    mode[e[:, 2] <= 0.0] = _DONE
    final = np.full(n, np.nan)
    final[mode == _DONE] = np.linalg.norm(e[mode == _DONE], axis=1)
    q_helix = np.hypot(k * LAMBDA1_MPS, lam2)
    q_circle = k * LAMBDA1_MPS
    if on_progress is not None and np.any(mode == _DONE):
        on_progress(int(np.sum(mode == _DONE)))
    for _ in range(max_iterations):
        act = np.flatnonzero(mode != _DONE)
        if act.size == 0:
            break
        ea, ka, ma = e[act], k[act], mode[act]
        sliding = ma == _SLIDING
        # Off the manifold: Rucker eq. (5); on it: the equivalent control u2 = 0.
        u2 = np.where(sliding, 0.0, rucker_sign_law_batch(ea, LAMBDA1_MPS, lam2[act]))
        q = np.where(sliding, q_circle[act], q_helix[act])
        dt = _STEP_FRACTION_OF_PERIOD * 2.0 * math.pi / q
        e_end = _advance(ea, u2, ka, dt)
        # Events, in the order they matter: termination, reaching / leaving the manifold.
        stop = e_end[:, 2] <= 0.0
        reach = ~sliding & (np.sign(e_end[:, 0]) != np.sign(ea[:, 0])) & (e_end[:, 1] < 0.0)
        leave = sliding & (e_end[:, 1] >= 0.0)
        event = stop | reach | leave
        frac = np.ones(act.size)
        if np.any(event):
            idx = np.flatnonzero(event)
            ev_stop = stop[idx]
            sgn0 = np.sign(ea[idx, 0])
            sl = sliding[idx]

            def happened(ee, ev_stop=ev_stop, sgn0=sgn0, sl=sl):
                hit_stop = ee[:, 2] <= 0.0
                hit_reach = ~sl & (np.sign(ee[:, 0]) != sgn0) & (ee[:, 1] < 0.0)
                hit_leave = sl & (ee[:, 1] >= 0.0)
                return hit_stop | hit_reach | hit_leave

            frac[idx] = _first_event_fraction(ea[idx], u2[idx], ka[idx], dt[idx], happened)
        e_new = np.where(event[:, None], _advance(ea, u2, ka, frac * dt), e_end)
        new_mode = ma.copy()
        done_now = e_new[:, 2] <= 0.0
        # At the bisected time the first event holds; for a helical case that is not the
        # end, it is the manifold being reached; for a sliding one, the tangent state.
        reached = ~sliding & event & ~done_now
        left = sliding & event & ~done_now
        e_new[reached, 0] = 0.0  # on the manifold e_x = 0 (the residual is bisection error)
        new_mode[reached] = _SLIDING
        new_mode[left] = _HELICAL
        new_mode[done_now] = _DONE
        e[act] = e_new
        mode[act] = new_mode
        fin = act[done_now]
        final[fin] = np.linalg.norm(e_new[done_now], axis=1)
        if on_progress is not None and fin.size:
            on_progress(fin.size)
    else:
        left = int(np.sum(mode != _DONE))
        raise RuntimeError(f'{left} cases did not reach e_z <= 0 in {max_iterations} iterations')
    return final


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    if getattr(args, 'realism', 'ideal') != 'ideal':
        raise StudyError(
            f'rucker-bound checks the error bound beta_1 of the ideal model (Rucker VI-VII): '
            f"--realism must be 'ideal', got {args.realism!r} (the lab disturbances: "
            'rucker-targets --realism lab, ablation)'
        )
    rng = np.random.default_rng(args.seed)
    cases = draw_cases(args.cases, rng)
    t0 = time.perf_counter()
    with common.progress(console, 'rucker-bound: simulating', args.cases) as advance:
        min_err = simulate_ideal_sign_law(cases, on_progress=advance)
    wall = time.perf_counter() - t0
    bound = error_bound(cases.lam_bar) / cases.k_per_m
    violations = int(np.sum(min_err > bound))
    result: dict[str, Any] = {
        'study': NAME,
        'seed': args.seed,
        'violations': violations,
        'wall_time_s': wall,
        'cases': [
            {
                'k_per_m': float(cases.k_per_m[i]),
                'lambda1_mps': LAMBDA1_MPS,
                'lambda2_radps': float(cases.lambda2_radps[i]),
                'lam_bar': float(cases.lam_bar[i]),
                'target_m': [float(v) for v in cases.e0_m[i]],
                'min_error_m': float(min_err[i]),
                'bound_m': float(bound[i]),
            }
            for i in range(args.cases)
        ],
    }
    dimless = min_err * cases.k_per_m
    ratio = min_err / bound
    table = Table(title='Rucker Fig. 2: ideal sign law vs error bound beta_1 (eq. 14)')
    table.add_column('quantity')
    table.add_column('paper', justify='right')
    table.add_column('ours', justify='right')
    table.add_row('cases', '1000', str(args.cases))
    table.add_row('bound violations', '0', str(violations))
    table.add_row('max min-error / bound', '< 1', f'{np.max(ratio):.3f}')
    table.add_row('median min-error / bound', '-', f'{np.median(ratio):.3f}')
    table.add_row('max dimensionless error k|e|', '-', f'{np.max(dimless):.4f}')
    table.add_row('beta_1 at lam_bar = 40', '0.0085', f'{float(error_bound(40.0)):.4f}')
    table.add_row('wall time [s]', '-', f'{wall:.2f}')
    console.print(table)
    return common.finish(
        args,
        console,
        NAME,
        result,
        lambda folder: [_plot(cases.lam_bar, dimless, folder / 'rucker_bound.png')],
    )


def _plot(lam_bar, dimless, path):
    plt = common.plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    grid = np.linspace(1.05, LAM_BAR_MAX, 400)
    ax.semilogy(lam_bar, dimless, '.', ms=3, label='simulated min k|e| (ideal sign law)')
    ax.semilogy(grid, error_bound(grid), 'r-', label=r'bound $\beta_1$ (eq. 14)')
    ax.set_xlabel(r'$\bar\lambda = \lambda_2 / (k \lambda_1)$')
    ax.set_ylabel('dimensionless minimum error k|e|')
    ax.set_title('Rucker Fig. 2 reproduction')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
