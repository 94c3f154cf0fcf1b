"""Shared plumbing of the studies: arguments, progress bars, output files."""

from __future__ import annotations

import argparse
import json
import math
import os
from collections.abc import Callable, Collection, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from needle_bringup import executors
from needle_bringup.argtypes import int_at_least, positive_number
from needle_bringup.errors import StudyError

__all__ = [
    'add_common_arguments',
    'finish',
    'output_dir',
    'positive_float',
    'positive_int',
    'progress',
    'write_json',
]


#: argparse type: an integer >= 1, with a message naming the value
positive_int = int_at_least(1)
#: argparse type: a non-negative integer seed
seed_int = int_at_least(0, 'an integer seed', 'seed ')
#: argparse type: a finite number > 0
positive_float = positive_number()


def add_common_arguments(parser: argparse.ArgumentParser, *, default_seed: int = 0) -> None:
    """--seed, --json, --out, --no-plots: the same on every study."""
    parser.add_argument(
        '--seed', type=seed_int, default=default_seed, help=f'random seed (default {default_seed})'
    )
    parser.add_argument('--json', type=Path, metavar='FILE', help='also write the results as JSON')
    add_output_arguments(
        parser, out_help='folder for PNG plots (default results/<study>/)', plots_help='PNG plots'
    )


def add_output_arguments(
    parser: argparse.ArgumentParser, *, out_help: str, plots_help: str
) -> None:
    """--out DIR (args.out: a Path, None for the command's default) and --no-plots ('skip the
    <plots_help>'): where a batch command writes its files, and whether it draws."""
    parser.add_argument('--out', type=Path, metavar='DIR', default=None, help=out_help)
    parser.add_argument('--no-plots', action='store_true', help=f'skip the {plots_help}')


def add_trials_argument(parser: argparse.ArgumentParser) -> None:
    """--trials: the trials per Fallahi Table 2 case (fallahi-table2 and the ablation)."""
    parser.add_argument(
        '--trials',
        type=positive_int,
        default=9,
        help='trials per Table 2 case (default 9, as in the paper)',
    )


def add_targets_argument(parser: argparse.ArgumentParser, tables: str) -> None:
    """--targets N: only the first N targets of the Rucker `tables` (rucker-targets, ablation)."""
    parser.add_argument(
        '--targets',
        type=positive_int,
        default=None,
        help=f'only the first N targets of {tables} (default all)',
    )


def output_dir(args: argparse.Namespace, study: str) -> Path:
    out = args.out if args.out is not None else Path('results') / study
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise StudyError(f'cannot create output folder {out}: {err.strerror}') from err
    return out


def finish(
    args: argparse.Namespace,
    console: Console,
    study: str,
    result: dict[str, Any],
    plot: Callable[[Path], list[Path]],
) -> dict[str, Any]:
    """The common end of a study: plots into the output folder (unless --no-plots), then JSON."""
    if not args.no_plots:
        result['plots'] = [str(p) for p in plot(output_dir(args, study))]
        console.print('plots: ' + ', '.join(result['plots']))
    if args.json:
        write_json(args.json, result)
        console.print(f'json: {args.json}')
    return result


def _clean(obj: Any) -> Any:
    """JSON has no NaN: write null instead, so strict parsers accept the file."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def write_json(path: Path, data: dict[str, Any]) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(_clean(data), indent=2) + '\n')
    except OSError as err:
        raise StudyError(f'cannot write JSON to {path}: {err.strerror}') from err


@contextmanager
def progress(console: Console, description: str, total: int) -> Iterator[Any]:
    """A rich progress bar; yields a callable advance(n=1)."""
    bar = Progress(
        TextColumn('[bold]{task.description}'),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )
    with bar:
        task = bar.add_task(description, total=total)

        def advance(n: int = 1) -> None:
            bar.update(task, advance=n)

        yield advance


def names_from(text: str, choices: Collection[str], option: str) -> list[str]:
    """The comma-separated names of `text` (blanks ignored), each one of `choices`.

    Raises:
        ValueError: none given or one not in `choices`, naming the `option`, the names refused
            and the choices.
    """
    chosen = [v.strip() for v in text.split(',') if v.strip()]
    bad = [v for v in chosen if v not in choices]
    if bad or not chosen:
        raise ValueError(f'{option}: unknown {bad or text!r}; choose from {", ".join(choices)}')
    return chosen


def add_feedback_argument(parser: argparse.ArgumentParser, default: str) -> None:
    parser.add_argument(
        '--feedback',
        choices=['ultrasound', 'em', 'kf', 'ground_truth'],
        default=default,
        help='sensing in the loop: ultrasound (B-mode frames generated at the probe plane, '
        'needle detection, Kalman filter), em (5-DOF EM tracker + UKF), kf (noisy position '
        f'fixes + Kalman filter), ground_truth (exact pose). Default {default}',
    )


def add_realism_argument(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    """--realism ideal|lab (default ideal); `help` says what it changes in this study."""
    from needle_bringup.realism import REALISMS

    parser.add_argument(
        '--realism',
        choices=REALISMS,
        default='ideal',
        help=help
        or "disturbance models: 'ideal' (the papers' models: what the simulation did so far) "
        "or 'lab' (the set-ups' disturbances, each value sourced in docs/realism.md). "
        'Default ideal',
    )


def add_workers_argument(parser: argparse.ArgumentParser) -> None:
    """--workers and --scheduler: where the trials run (needle_bringup.executors)."""
    parser.add_argument(
        '--workers',
        type=positive_int,
        default=min(2, os.cpu_count() or 1),
        help='processes running trials in parallel on this machine (default: min(2, CPUs)); '
        'results do not depend on it, every trial has its own seed',
    )
    parser.add_argument(
        '--scheduler',
        metavar='tcp://HOST:PORT',
        default=None,
        help='run the trials on the workers of this Dask scheduler instead (default: '
        f'${executors.SCHEDULER_ENV} if set); same results as in process for the same seed',
    )


def _law(text: str) -> str:
    """argparse type: a registered controller_type (plug-ins included), else the reason."""
    from needle_controller.registry import unknown_law

    problem = unknown_law(text)
    if problem is not None:
        raise argparse.ArgumentTypeError(problem)
    return text


def add_controller_argument(parser: argparse.ArgumentParser) -> None:
    """--controller: run another law (a plug-in too) on the study's very trials."""
    parser.add_argument(
        '--controller',
        type=_law,
        default='fallahi_pwm_smc',
        metavar='TYPE',
        help='steering law (a controller_type: shipped or plug-in, see `needle plugins`) run '
        "on the same trials (same seeds: the same tissues and draws); other laws get the set-up's "
        'insertion speed and depth where they take them, their own defaults otherwise '
        '(default fallahi_pwm_smc)',
    )


def executor(args: argparse.Namespace) -> executors.Executor:
    """The executor the command line asks for (--scheduler / $DASK_SCHEDULER_ADDRESS, else
    --workers); use it as a context manager."""
    return executors.make_executor(
        workers=getattr(args, 'workers', 1), scheduler=getattr(args, 'scheduler', None)
    )


def report_reruns(console: Console, ex: executors.Executor) -> None:
    """Say which trials had to be run again (a worker died under them)."""
    for r in ex.reruns:
        console.print(f're-run: trial {r.label} ran {r.runs} times ({r.reason})', style='yellow')


def parallel_map(
    fn,
    jobs: list,
    *,
    seed: int,
    workers: int = 1,
    executor: executors.Executor | None = None,
    advance: Callable[[], None] | None = None,
) -> Iterator[tuple[Any, Any]]:
    """Yield (job, fn(job, seed)) in job order, run by `executor` (default: a local pool of
    `workers` processes; 1: in this process); `advance()` is called as each trial completes."""
    if executor is not None:
        results = executor.run(fn, jobs, seed, on_done=advance)
    else:
        with executors.make_executor(workers=workers if len(jobs) > 1 else 1) as ex:
            results = ex.run(fn, jobs, seed, on_done=advance)
    yield from zip(jobs, results, strict=True)


def plt():
    """matplotlib.pyplot with a headless backend (studies run on servers and in CI)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as pyplot

    return pyplot
