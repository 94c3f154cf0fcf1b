"""`make results`: the README's results blocks, written from the studies' JSON.

Three marked blocks in README.md:

* ``results:full`` - the acceptance settings (9 trials per Table 2 case, all Rucker targets of
  Tables I-II, the five PWM periods), `--realism ideal` and `lab`: the figures the README
  quotes. Minutes of CPU.
* ``results:quick`` - the same tables at the quick settings recorded in its header; a test
  (tests/needle_bringup/test_results_block.py) recomputes them from the code of the commit and
  fails when the committed block differs.
* ``results:ultrasound`` - Fallahi Table 2 with ultrasound in the loop (`needle study
  fallahi-table2 --feedback ultrasound`, 9 trials per case, ideal realism): measured and true
  beside the paper, and the detector's figures. Two minutes of CPU.

Each block's first line records its settings as JSON, so the block says what produced it:

    python -m needle_bringup.results [--quick | --full | --ultrasound] [--readme README.md]
        [--workers W]

The realism table of docs/realism.md is regenerated too (``--realism-doc``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.console import Console

__all__ = [
    'FULL',
    'QUICK',
    'ULTRASOUND',
    'compute',
    'compute_ultrasound',
    'render',
    'render_ultrasound',
    'replace_block',
    'update_realism_doc',
]

#: the acceptance settings
FULL: dict[str, Any] = {
    'seed': 0,
    'table2_trials': 9,
    'rucker_targets': None,  # all of Tables I and II
    'averaging_periods': [0.25, 0.5, 1.0, 2.0, 4.0],
    'averaging_depth_mm': 140.0,
}
#: what the results test recomputes
QUICK: dict[str, Any] = {
    'seed': 0,
    'table2_trials': 1,
    'rucker_targets': 2,  # the first two targets of each table
    'averaging_periods': [0.5, 1.0],
    'averaging_depth_mm': 20.0,
}
#: the ultrasound-in-the-loop Table 2 (its own block: the imaging makes it the slow one)
ULTRASOUND: dict[str, Any] = {'seed': 0, 'table2_trials': 9, 'realism': 'ideal'}
_BEGIN = '<!-- results:{name} {settings} -->'
_END = '<!-- results:{name} end -->'


def _table2(
    settings: dict[str, Any], realism: str, workers: int, feedback: str = 'kf'
) -> dict[str, Any]:
    from needle_bringup.studies import fallahi_table2 as t2

    runs = t2.run_cases(
        settings['table2_trials'],
        settings['seed'],
        feedback=feedback,
        realism=realism,
        workers=workers,
    )
    cases = [t2.summarize_case(case, res) for case, res in runs.items()]
    if feedback == 'ultrasound':
        for out, res in zip(cases, runs.values(), strict=True):
            out['sensing'] = [r.sensing for r in res]
    return {'cases': cases, 'acceptance': t2.acceptance(cases)}


def compute_ultrasound(settings: dict[str, Any], workers: int = 2) -> dict[str, Any]:
    """The ultrasound block's data: Table 2 with ultrasound feedback."""
    return _table2(settings, settings['realism'], workers, feedback='ultrasound')


def render_ultrasound(data: dict[str, Any]) -> str:
    """Markdown of the ultrasound block: paper / measured / true per column, detection."""
    from needle_bringup.studies.fallahi_table2 import PAPER_TABLE2_MM

    lines = [
        'mm, pooled over the trials of a case; each cell: paper / measured (the filtered '
        'estimate, as the paper) / true tip.',
        '',
        '| case | axis | MAE | std | RMSE | max |',
        '|---|---|---|---|---|---|',
    ]
    for case in data['cases']:
        paper = PAPER_TABLE2_MM[case['case']]
        for ai, axis in enumerate(('x', 'y')):
            p, m, t = paper[ai], case['measured'][axis], case[axis]
            cells = [
                f'{_f(p[i])} / {_f(m[key])} / {_f(t[key])}'
                for i, key in enumerate(('mae_mm', 'std_mm', 'rmse_mm', 'max_mm'))
            ]
            lines.append(f'| {case["case"] if ai == 0 else ""} | {axis} | ' + ' | '.join(cells))
            lines[-1] += ' |'
    rotation = ', '.join(
        f'case {c["case"]} {math.degrees(c["total_rotation_rad_mean"]):.0f}' for c in data['cases']
    )
    # the study's own summary line: the mean of the runs' rates, the RMS of their RMS errors
    runs = [r for c in data['cases'] for r in c['sensing'] if 'detection_rms_mm' in r]
    rate = sum(r['detection_rate'] for r in runs) / len(runs)
    rms = math.sqrt(sum(r['detection_rms_mm'] ** 2 for r in runs) / len(runs))
    lines += [
        '',
        f'Detection rate {100 * rate:.1f} % (mean of the {len(runs)} insertions, '
        f'{sum(r["frames"] for r in runs)} frames), detection error RMS {rms:.3f} mm; mean '
        f'total rotation per insertion [deg]: {rotation}.',
    ]
    return '\n'.join(lines) + '\n'


def _rucker(settings: dict[str, Any], realism: str, workers: int) -> dict[str, Any]:
    from needle_bringup.studies import ablation, common, rucker_targets
    from needle_planner import reachability as reach

    n = settings['rucker_targets']
    phantom = list(reach.RUCKER_PHANTOM_TARGETS_MM)[:n]
    liver = list(reach.RUCKER_LIVER_TARGETS_MM)[:n]
    # (table, index, target [mm], overrides, realism): ablation.rucker_row's job
    jobs: list[tuple[int, int, Any, dict[str, Any], str]] = [
        (1, i, t, {}, realism) for i, t in enumerate(phantom)
    ]
    jobs += [(2, i, t, {}, realism) for i, t in enumerate(liver)]
    out: dict[str, Any] = {'phantom': [], 'liver': [], 'deformation': []}
    for j, row in common.parallel_map(
        ablation.rucker_row, jobs, seed=settings['seed'], workers=workers
    ):
        out['phantom' if j[0] == 1 else 'liver'].append(row)
    return {'targets': out, 'summary': rucker_targets.summary(out)}


def _averaging(settings: dict[str, Any], workers: int) -> list[dict[str, Any]]:
    from needle_bringup.studies import common
    from needle_bringup.studies import fallahi_averaging as fa

    depth = settings['averaging_depth_mm'] * 1e-3
    jobs = [
        (gain, eta, T, depth, 'instant', 'ideal')
        for gain, eta in fa.GAINS.items()
        for T in settings['averaging_periods']
    ]
    rows = [
        row
        for _j, row in common.parallel_map(fa.one_run, jobs, seed=settings['seed'], workers=workers)
    ]
    for gain in fa.GAINS:
        g = sorted((r for r in rows if r['gain'] == gain), key=lambda r: r['pwm_period_s'])
        for a, b in itertools.pairwise(g):
            if b['pwm_period_s'] == 2.0 * a['pwm_period_s']:
                a['deviation_fall_per_halving'] = 1.0 - (
                    a['max_switched_vs_averaged_mm'] / b['max_switched_vs_averaged_mm']
                )
    return rows


def compute(settings: dict[str, Any], workers: int = 2) -> dict[str, Any]:
    """Every table of a block, as JSON-ready data."""
    return {
        'table2': {r: _table2(settings, r, workers) for r in ('ideal', 'lab')},
        'rucker': {r: _rucker(settings, r, workers) for r in ('ideal', 'lab')},
        'averaging': _averaging(settings, workers),
    }


def _f(v: float) -> str:
    return f'{v:.2f}'


def render(data: dict[str, Any]) -> str:
    """Markdown of the tables (the block's body)."""
    from needle_bringup.studies.fallahi_table2 import PAPER_TABLE2_MM, bias_ratio

    lines = [
        '**Fallahi Table 2** (`needle study fallahi-table2 --realism ideal|lab`, kf feedback), '
        'mm, pooled over the trials: measured (the filtered estimate, as the paper) and true '
        'MAE, the signed mean, |mean| / MAE, the max targeting error (final depth, max over '
        'trials). Paper: MAE, implied |mean| = sqrt(RMSE^2 - std^2), max.',
        '',
        '| case | axis | paper MAE / \\|mean\\| / max | ideal measured MAE / mean / max '
        '| lab measured MAE / mean / \\|mean\\|/MAE / final max | lab true MAE |',
        '|---|---|---|---|---|---|',
    ]
    ideal, lab = data['table2']['ideal']['cases'], data['table2']['lab']['cases']
    for ci_ideal, ci_lab in zip(ideal, lab, strict=True):
        case = ci_lab['case']
        paper = PAPER_TABLE2_MM[case]
        for ai, axis in enumerate(('x', 'y')):
            p = paper[ai]
            implied = max(p[2] ** 2 - p[1] ** 2, 0.0) ** 0.5
            mi, ml = ci_ideal['measured'][axis], ci_lab['measured'][axis]
            lines.append(
                f'| {case if ai == 0 else ""} | {axis} | {_f(p[0])} / {_f(implied)} / {_f(p[3])} '
                f'| {_f(mi["mae_mm"])} / {mi["mean_mm"]:+.2f} / '
                f'{_f(ci_ideal["measured"]["final_max_mm"][axis])} '
                f'| {_f(ml["mae_mm"])} / {ml["mean_mm"]:+.2f} / {bias_ratio(ml):.2f} / '
                f'{_f(ci_lab["measured"]["final_max_mm"][axis])} '
                f'| {_f(ci_lab[axis]["mae_mm"])} |'
            )
    acc = data['table2']['lab']['acceptance']
    lines += [
        '',
        f'lab: measured MAE within 1.5x of the paper in {acc["mae_within_1_5x"]} of 6 rows; '
        f'|mean| / MAE >= 0.6 in {acc["bias_ratio_ge_0_6"]} of 6 rows.',
        '',
        '**Rucker Tables I-II** (`needle study rucker-targets --tables 1,2 --realism '
        'ideal|lab`, EM feedback), mean tip error over the targets once the stages stopped, '
        'mm (paper: filtered position, 0.46 / 0.40):',
        '',
        '| table | targets | ideal filtered / true | lab filtered / true '
        '| lab filtered within 2x |',
        '|---|---|---|---|---|',
    ]
    for key, label in (('phantom', 'I phantom'), ('liver', 'II liver')):
        si = data['rucker']['ideal']['summary'][key]
        sl = data['rucker']['lab']['summary'][key]
        n = len(data['rucker']['lab']['targets'][key])
        lines.append(
            f'| {label} | {n} | {si["mean_filtered_error_mm"]:.3f} / '
            f'{si["mean_tip_error_mm"]:.3f} | {sl["mean_filtered_error_mm"]:.3f} / '
            f'{sl["mean_tip_error_mm"]:.3f} | {"yes" if sl["filtered_within_2x"] else "no"} |'
        )
    lines += [
        '',
        '**Fallahi averaging** (`needle study fallahi-averaging`, case 1, exact pose feedback, '
        'instant rotations): saturated ticks, PWM periods with 0 < d < 1, the largest distance '
        'between the switched plant and the averaged model (4)/(8) under the same law:',
        '',
        '| gain | eta [mm/s^2] | T [s] | saturated | 0 < d < 1 | switched vs averaged [mm] | '
        'fall per halving | MAE [mm] | rotation [deg] |',
        '|---|---|---|---|---|---|---|---|---|',
    ]
    for r in sorted(data['averaging'], key=lambda r: (r['gain'], r['pwm_period_s'])):
        fall = r.get('deviation_fall_per_halving')
        lines.append(
            f'| {r["gain"]} | {r["eta_mps2"] * 1e3:.2g} | {r["pwm_period_s"]:g} | '
            f'{100 * r["saturated_fraction"]:.0f} % | '
            f'{100 * r["intermediate_duty_fraction"]:.0f} % | '
            f'{r["max_switched_vs_averaged_mm"]:.3f} | '
            f'{"" if fall is None else f"{100 * fall:.0f} %"} | {r["mae_mm"]:.3f} | '
            f'{r["total_rotation_deg"]:.0f} |'
        )
    return '\n'.join(lines) + '\n'


def replace_block(text: str, name: str, settings: dict[str, Any], body: str) -> str:
    """text with the block `name` (begin/end markers) replaced; appended if missing."""
    begin = _BEGIN.format(name=name, settings=json.dumps(settings, sort_keys=True))
    end = _END.format(name=name)
    pattern = re.compile(
        re.escape(f'<!-- results:{name} ') + r'.*?-->\n.*?' + re.escape(end), re.DOTALL
    )
    block = f'{begin}\n{body}{end}'
    if pattern.search(text):
        return pattern.sub(lambda _m: block, text, count=1)
    return text.rstrip('\n') + '\n\n' + block + '\n'


def block_settings(text: str, name: str) -> dict[str, Any] | None:
    """The settings recorded in block `name`, or None without the block."""
    m = re.search(re.escape(f'<!-- results:{name} ') + r'(\{.*?\}) -->', text)
    return None if m is None else json.loads(m.group(1))


def block_body(text: str, name: str) -> str | None:
    m = re.search(
        re.escape(f'<!-- results:{name} ') + r'.*?-->\n(.*?)' + re.escape(_END.format(name=name)),
        text,
        re.DOTALL,
    )
    return None if m is None else m.group(1)


_DOC_BEGIN = '<!-- realism-table:begin'
_DOC_END = '<!-- realism-table:end -->'


def update_realism_doc(text: str) -> str:
    """docs/realism.md with its parameter table regenerated from needle_bringup.realism."""
    from needle_bringup.realism import markdown_table

    i = text.index(_DOC_BEGIN)
    j = text.index('\n', i) + 1
    k = text.index(_DOC_END)
    return text[:j] + markdown_table() + text[k:]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m needle_bringup.results', description=__doc__)
    parser.add_argument('--readme', type=Path, default=Path('README.md'))
    parser.add_argument('--realism-doc', type=Path, default=Path('docs/realism.md'))
    parser.add_argument('--workers', type=int, default=2)
    which = parser.add_mutually_exclusive_group()
    which.add_argument('--quick', action='store_true', help='only the quick block')
    which.add_argument('--full', action='store_true', help='only the full block')
    which.add_argument(
        '--ultrasound', action='store_true', help='only the ultrasound-in-the-loop block'
    )
    parser.add_argument('--json', type=Path, help='also write the data as JSON')
    args = parser.parse_args(argv)
    console = Console()
    doc = args.realism_doc.read_text('utf8')
    args.realism_doc.write_text(update_realism_doc(doc), 'utf8')
    text = args.readme.read_text('utf8')
    data_out = {}
    only = next((n for n in ('quick', 'full', 'ultrasound') if getattr(args, n)), None)
    blocks = (
        ('quick', QUICK, compute, render),
        ('full', FULL, compute, render),
        ('ultrasound', ULTRASOUND, compute_ultrasound, render_ultrasound),
    )
    for name, settings, make, show in blocks:
        if only is not None and name != only:
            continue
        console.print(f'results:{name}: computing {json.dumps(settings)}')
        data = make(settings, workers=args.workers)
        data_out[name] = data
        text = replace_block(text, name, settings, show(data))
    args.readme.write_text(text, 'utf8')
    if args.json:
        from needle_bringup.studies.common import write_json

        write_json(args.json, data_out)
    console.print(f'wrote {args.readme} and {args.realism_doc}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
