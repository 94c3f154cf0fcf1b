"""`needle sweep SPEC.yaml`: a grid or a seeded random sample of parameters, N trials per point.

Each trial is one in-process run of a scenario (the graph's cores in the lockstep order:
needle_bringup.inprocess) with the point's parameters, on the executor the command line asks
for (--workers, --scheduler / $DASK_SCHEDULER_ADDRESS: needle_bringup.executors). The spec::

    scenario: fallahi_case1        # a scenario name or a .yaml path (relative to the spec)
    trials: 3                      # trials per point
    seed: 0                        # trial k has the scenario seed derived from (seed, k):
                                   # the same draws at every point (paired comparisons)
    sample: grid                   # or: random (then `points: N` points drawn with `seed`)
    fixed:                         # set at every point (optional)
      needle_tracker.feedback: kf
      needle_run.end.depth_m: 0.03
    parameters:                    # <node>.<parameter>, needle_run.<key>, global.<parameter>
      needle_controller.controller_type: [fallahi_pwm_smc, pd_spin]      # a list of values
      needle_plant.inhomogeneity: {start: 0.0, stop: 0.1, num: 3}       # grid: evenly spaced
      needle_tracker.sensor_sigma_m: {low: 1.0e-4, high: 4.0e-4}        # random: uniform
      needle_plant.curvature_per_m: {low: 2.0, high: 3.0, log: true}    # random: log-uniform

Names: ``<node>.<parameter>`` is a parameter of a node of the scenario as the node declares it
(``needle_controller.fallahi_pwm_smc.omega_per_s``, ``needle_plant.tissue``);
``needle_run.realism``, ``needle_run.end.depth_m``, ``needle_run.end.time_limit_s`` are the
orchestration block's; ``global.<parameter>`` is the ``/**`` section's (control_period_s, ...).
Every name, every value's type and every point's scenario (each package's own validator and
the cross-node checks) is checked before any trial runs; an error names the parameter, the
value and the rule.

Output (``--out DIR``, default ``results/sweep_<spec>/``): ``trials.parquet`` and
``trials.csv``, one row per trial (the point's parameters, the seed, the true and measured
error metrics of the realism issue: per-axis MAE / std / RMSE / max / mean and the final tip
error, rotation, end reason); ``summary.json`` (per point: mean and 95 % confidence interval);
``sweep_<parameter>.png`` (errors against each swept parameter with 95 % confidence bands).
Trials are appended to ``trials.jsonl`` as they complete, so a sweep that is interrupted and
started again runs only the trials not yet in it (a trial is identified by its scenario,
point and trial seed).
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import itertools
import json
import math
import sys
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from rich.console import Console
from rich.table import Table

from needle_bringup.errors import NeedleBringupError

__all__ = [
    'METRIC_COLUMNS',
    'SweepError',
    'SweepSpec',
    'add_arguments',
    'load_spec',
    'run',
    'sweep_trial',
]

#: per-trial metric columns of the table (mm, rad, s), true then measured
AXIS_STATS = ('mae_mm', 'std_mm', 'rmse_mm', 'max_mm', 'mean_mm')
METRIC_COLUMNS: tuple[str, ...] = (
    *(f'true_{a}_{s}' for a in 'xy' for s in AXIS_STATS),
    'true_final_error_mm',
    *(f'measured_{a}_{s}' for a in 'xy' for s in AXIS_STATS),
    'measured_final_error_mm',
    'total_rotation_rad',
    'mode_switches',
    'sim_time_s',
)
_RUN_KEYS = ('needle_run.realism', 'needle_run.end.depth_m', 'needle_run.end.time_limit_s')
_SPEC_KEYS = {'scenario', 'trials', 'seed', 'sample', 'points', 'fixed', 'parameters'}
JOURNAL = 'trials.jsonl'


class SweepError(NeedleBringupError, ValueError):
    """A sweep spec that cannot run (naming the key, the value and the rule)."""


# ------------------------------------------------------------------------------------ spec


@dataclass(frozen=True)
class Axis:
    """One swept parameter: its dotted name and how its values are given."""

    name: str
    values: tuple[Any, ...] | None = None  # a list (grid or random choice)
    low: float | None = None  # random: uniform (log-uniform with log) in [low, high]
    high: float | None = None
    log: bool = False

    def grid(self) -> tuple[Any, ...]:
        if self.values is None:
            raise SweepError(
                f'parameters.{self.name}: a grid needs a list or {{start, stop, num}}, '
                'got {low, high} (random sampling only)'
            )
        return self.values

    def draw(self, rng: np.random.Generator) -> Any:
        if self.values is not None:
            return self.values[int(rng.integers(len(self.values)))]
        assert self.low is not None and self.high is not None
        if self.log:
            return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep spec (see the module doc)."""

    name: str
    scenario: Any  # needle_bringup.scenario.Scenario, fixed values applied
    trials: int
    seed: int
    sample: str
    points_n: int | None
    fixed: dict[str, Any]
    axes: tuple[Axis, ...]

    def points(self) -> list[dict[str, Any]]:
        """The points: name -> value, in a fixed order (grid: row-major; random: drawn)."""
        if self.sample == 'grid':
            names = [a.name for a in self.axes]
            return [
                dict(zip(names, combo, strict=True))
                for combo in itertools.product(*(a.grid() for a in self.axes))
            ]
        rng = np.random.default_rng([self.seed, 0x5EE9])
        assert self.points_n is not None
        return [{a.name: a.draw(rng) for a in self.axes} for _ in range(self.points_n)]

    def trial_seed(self, k: int) -> int:
        """The scenario seed of trial k: from (seed, k), the same at every point."""
        return int(np.random.SeedSequence([self.seed, k]).generate_state(1)[0])


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _parameter_default(scenario, name: str) -> Any:
    """The declared default of dotted `name` (its type is the values' type)."""
    from needle_bringup.scenario import NODE_SECTIONS, _parameters

    if name in _RUN_KEYS:
        return {'needle_run.realism': 'ideal'}.get(name, 0.0)
    head, _, rest = name.partition('.')
    if head == 'global':
        for node in scenario.nodes:
            table = _parameters(node)
            if rest in table:
                return table[rest][0]
        raise SweepError(
            f'unknown parameter {name!r}: no node of scenario {scenario.name} '
            f'({", ".join(scenario.nodes)}) declares {rest!r}'
        )
    if head == 'needle_run':
        raise SweepError(
            f'unknown parameter {name!r}; the orchestration keys a sweep can set: '
            f'{", ".join(_RUN_KEYS)}'
        )
    if head not in NODE_SECTIONS:
        raise SweepError(
            f'unknown parameter {name!r}: {head!r} is no node; names are <node>.<parameter> '
            f'with a node of {", ".join(NODE_SECTIONS)}, needle_run.<key> or global.<parameter>'
        )
    if head not in scenario.nodes:
        raise SweepError(
            f'parameter {name!r}: {head} is not a node of scenario {scenario.name} '
            f'({", ".join(scenario.nodes)})'
        )
    table = _parameters(head)
    if rest not in table:
        close = sorted(k for k in table if k.split('.')[-1] == rest.split('.')[-1])
        hint = f'; did you mean {", ".join(head + "." + c for c in close)}?' if close else ''
        raise SweepError(f'unknown parameter {name!r}: {head} declares no {rest!r}{hint}')
    return table[rest][0]


def _check_value(name: str, value: Any, default: Any, where: str) -> Any:
    """`value` of the type of `default` (int for a float parameter is fine), else SweepError."""
    if isinstance(default, bool):
        ok = isinstance(value, bool)
        kind = 'true or false'
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool)
        kind = 'an integer'
    elif isinstance(default, float):
        ok = _is_number(value) and math.isfinite(value)
        value = float(value) if ok else value
        kind = 'a finite number'
    elif isinstance(default, str):
        ok = isinstance(value, str)
        kind = 'a string'
    elif isinstance(default, list | tuple):
        ok = isinstance(value, list | tuple) and all(_is_number(v) for v in value)
        kind = 'a list of numbers'
    else:  # pragma: no cover - every declared parameter has one of these types
        ok, kind = True, type(default).__name__
    if not ok:
        raise SweepError(f'{where}: {name} takes {kind}, got {value!r} ({type(value).__name__})')
    return value


def _axis(name: str, given: Any, default: Any, sample: str) -> Axis:
    where = f'parameters.{name}'
    if isinstance(given, list):
        if not given:
            raise SweepError(f'{where}: the list of values is empty')
        values = tuple(_check_value(name, v, default, where) for v in given)
        return Axis(name, values=values)
    if not isinstance(given, Mapping):
        raise SweepError(
            f'{where}: give a list of values, {{start, stop, num}} or {{low, high}}, got {given!r}'
        )
    keys = set(given)
    numeric = _is_number(default)
    if (
        keys == {'start', 'stop', 'num'}
        or keys == {'low', 'high'}
        or keys == {'low', 'high', 'log'}
    ):
        if not numeric:
            raise SweepError(
                f'{where}: a range needs a numeric parameter, but {name} takes '
                f'{type(default).__name__} values (default {default!r}); give a list'
            )
    else:
        raise SweepError(
            f'{where}: unknown range keys {sorted(keys)}; use {{start, stop, num}} (grid) or '
            '{low, high[, log]} (random)'
        )
    if 'num' in given:
        start = _check_value(name, given['start'], 0.0, f'{where}.start')
        stop = _check_value(name, given['stop'], 0.0, f'{where}.stop')
        num = given['num']
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise SweepError(f'{where}.num must be an integer >= 1, got {num!r}')
        grid = np.linspace(start, stop, num)
        if isinstance(default, int) and not isinstance(default, bool):
            ints = np.round(grid)
            if not np.allclose(ints, grid):
                raise SweepError(
                    f'{where}: {name} is an integer parameter; linspace({start}, {stop}, {num}) '
                    f'gives non-integers {grid.tolist()}'
                )
            return Axis(name, values=tuple(int(v) for v in ints))
        return Axis(name, values=tuple(float(v) for v in grid))
    if sample != 'random':
        raise SweepError(f'{where}: {{low, high}} is for sample: random; a grid needs a list')
    low = _check_value(name, given['low'], 0.0, f'{where}.low')
    high = _check_value(name, given['high'], 0.0, f'{where}.high')
    log = given.get('log', False)
    if not isinstance(log, bool):
        raise SweepError(f'{where}.log must be true or false, got {log!r}')
    if not low < high:
        raise SweepError(f'{where}: low must be < high, got low={low}, high={high}')
    if log and low <= 0:
        raise SweepError(f'{where}: a log range needs low > 0, got {low}')
    if isinstance(default, int) and not isinstance(default, bool):
        raise SweepError(f'{where}: {name} is an integer parameter; give a list of values')
    return Axis(name, low=float(low), high=float(high), log=log)


def apply(scenario, values: Mapping[str, Any]):
    """A copy of `scenario` with dotted `values` set (node sections, needle_run, global)."""
    from needle_bringup.scenario import EndRule

    sections = copy.deepcopy(dict(scenario.sections))
    global_params = dict(scenario.global_params)
    end = scenario.end
    realism = scenario.realism
    for name, value in values.items():
        head, _, rest = name.partition('.')
        if name == 'needle_run.realism':
            realism = value
        elif name == 'needle_run.end.depth_m':
            end = EndRule(float(value), end.time_limit_s, end.controller_done)
        elif name == 'needle_run.end.time_limit_s':
            end = EndRule(end.depth_m, float(value), end.controller_done)
        elif head == 'global':
            global_params[rest] = value
        else:
            sections.setdefault(head, {})[rest] = list(value) if isinstance(value, tuple) else value
    out = replace(scenario, sections=sections, global_params=global_params, end=end)
    return out.with_overrides(realism=realism) if realism != scenario.realism else out


def load_spec(path: Path) -> SweepSpec:
    """Read and check a sweep spec; every point's scenario is validated too.

    Raises:
        SweepError: the first problem (unknown key or parameter, wrong value type, a range of
            the wrong kind, a point that a node package refuses), naming it.
    """
    from needle_bringup.scenario import ScenarioError, load_scenario, refuse_unknown_keys

    try:
        doc = yaml.safe_load(path.read_text('utf8'))
    except OSError as err:
        raise SweepError(f'cannot read sweep spec {path}: {err.strerror}') from None
    except yaml.YAMLError as err:
        raise SweepError(f'sweep spec {path} is not valid YAML: {err}') from None
    if not isinstance(doc, dict):
        raise SweepError(f'sweep spec {path} must be a mapping of {sorted(_SPEC_KEYS)}')
    refuse_unknown_keys(doc, sorted(_SPEC_KEYS), str(path), SweepError)
    for key in ('scenario', 'parameters'):
        if key not in doc:
            raise SweepError(f'{path}: {key!r} is missing')
    trials = doc.get('trials', 1)
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise SweepError(f'trials must be an integer >= 1, got {trials!r}')
    seed = doc.get('seed', 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SweepError(f'seed must be an integer >= 0, got {seed!r}')
    sample = doc.get('sample', 'grid')
    if sample not in ('grid', 'random'):
        raise SweepError(f"sample must be 'grid' or 'random', got {sample!r}")
    points_n = doc.get('points')
    if sample == 'random' and (
        isinstance(points_n, bool) or not isinstance(points_n, int) or points_n < 1
    ):
        raise SweepError(f'sample: random needs points: an integer >= 1, got {points_n!r}')
    if sample == 'grid' and points_n is not None:
        raise SweepError('points is for sample: random; a grid has the points of its lists')
    source = str(doc['scenario'])
    if source.endswith(('.yaml', '.yml')) and not Path(source).is_absolute():
        source = str((path.parent / source).resolve())
    try:
        base = load_scenario(source)
    except ScenarioError as err:
        raise SweepError(f'scenario: {err}') from None
    fixed = doc.get('fixed') or {}
    params = doc['parameters']
    if not isinstance(fixed, dict):
        raise SweepError(f'fixed must map dotted names to values, got {fixed!r}')
    if not isinstance(params, dict) or not params:
        raise SweepError(f'parameters must map dotted names to values or ranges, got {params!r}')
    for name, value in fixed.items():
        _check_value(name, value, _parameter_default(base, name), f'fixed.{name}')
    both = sorted(set(fixed) & set(params))
    if both:
        raise SweepError(f'{both} both fixed and swept; keep each in one place')
    scenario = apply(base, fixed)
    axes = tuple(
        _axis(name, given, _parameter_default(scenario, name), sample)
        for name, given in params.items()
    )
    spec = SweepSpec(path.stem, scenario, trials, seed, sample, points_n, dict(fixed), axes)
    for i, point in enumerate(spec.points()):
        try:
            apply(scenario, point).validate()
        except ScenarioError as err:
            raise SweepError(f'point {i} ({_point_text(point)}): {err}') from None
    return spec


def _point_text(point: Mapping[str, Any]) -> str:
    return ', '.join(f'{k}={v!r}' for k, v in point.items())


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return list(value)
    return value


def trial_id(spec: SweepSpec, point: Mapping[str, Any], seed: int) -> str:
    """A trial's identity: scenario, fixed values, point and trial seed (not its position)."""
    key = json.dumps(
        {
            'scenario': spec.scenario.source,
            'fixed': {k: _plain(v) for k, v in sorted(spec.fixed.items())},
            'point': {k: _plain(v) for k, v in sorted(point.items())},
            'seed': seed,
        },
        sort_keys=True,
    )
    return hashlib.sha256(key.encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------ trials


def _axis_columns(prefix: str, axis) -> dict[str, float]:
    nan = float('nan')
    if axis is None:
        return {f'{prefix}_{s}': nan for s in AXIS_STATS}
    d = axis.as_dict()
    return {f'{prefix}_{s}': float(d[s]) for s in AXIS_STATS}


@dataclass(frozen=True)
class SweepJob:
    """One trial of a sweep: the scenario with the point and the trial seed applied."""

    scenario: Any
    trial_id: str
    point: int
    trial: int

    def __repr__(self) -> str:  # how executors name the trial in reports
        return f'point {self.point} trial {self.trial} ({self.trial_id})'


def sweep_trial(job: SweepJob, _seed: int) -> dict[str, Any]:
    """One trial -> the metrics row.

    A trial whose models raise is recorded with the error (and NaN metrics) rather than
    stopping the sweep: run again it would raise again.
    """
    from needle_bringup.inprocess import run_scenario

    scenario, tid = job.scenario, job.trial_id
    t0 = time.perf_counter()
    row: dict[str, Any] = {'trial_id': tid, 'error': None}
    try:
        # the models' warnings (e.g. Fallahi's reaching condition) go into the row, once each,
        # and the sweep prints each distinct one once
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter('always')
            result = run_scenario(scenario)
        row['warnings'] = sorted({str(w.message) for w in caught})
    except Exception as err:
        row['error'] = f'{type(err).__name__}: {err}'
        row.update({c: float('nan') for c in METRIC_COLUMNS})
        row['end_reason'] = 'error'
        row['wall_s'] = time.perf_counter() - t0
        return row
    m = result.metrics
    row.update(_axis_columns('true_x', m.x))
    row.update(_axis_columns('true_y', m.y))
    row['true_final_error_mm'] = float(m.final_error_mm)
    row.update(_axis_columns('measured_x', m.measured_x))
    row.update(_axis_columns('measured_y', m.measured_y))
    row['measured_final_error_mm'] = float(m.final_measured_error_mm)
    row['total_rotation_rad'] = float(m.total_rotation_rad)
    row['mode_switches'] = float(m.mode_switches)
    row['sim_time_s'] = float(result.t_s[-1])
    row['end_reason'] = result.end_reason
    row['wall_s'] = time.perf_counter() - t0
    return row


# ------------------------------------------------------------------------------------ output


def read_journal(path: Path) -> dict[str, dict[str, Any]]:
    """trial_id -> row of the trials recorded so far. A torn last line (the sweep killed while
    writing it) is cut off, so that the next trial appended starts on a line of its own."""
    rows: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return rows
    data = path.read_bytes()
    if data and not data.endswith(b'\n'):
        with open(path, 'r+b') as f:
            f.truncate(data.rfind(b'\n') + 1)
    for line in path.read_text('utf8').splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # the line being written when the sweep was killed
        rows[row['trial_id']] = row
    return rows


def _json_line(row: dict[str, Any]) -> str:
    def clean(v: Any) -> Any:
        return None if isinstance(v, float) and not math.isfinite(v) else v

    return json.dumps({k: clean(v) for k, v in row.items()}) + '\n'


def write_table(rows: list[dict[str, Any]], out: Path, columns: list[str]) -> list[Path]:
    """trials.parquet and trials.csv (pyarrow), one row per trial, in `columns` order."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    data = {c: [r.get(c) for r in rows] for c in columns}
    for c in columns:  # JSON null back to NaN in numeric columns
        if c in METRIC_COLUMNS or c == 'wall_s':
            data[c] = [float('nan') if v is None else float(v) for v in data[c]]
    table = pa.table(data)
    parquet, csv = out / 'trials.parquet', out / 'trials.csv'
    pq.write_table(table, parquet)
    pacsv.write_csv(table, csv)
    return [parquet, csv]


def _ci95(values: list[float]) -> tuple[float, float, int]:
    """(mean, half width of the 95 % confidence interval of the mean (Student t), n)."""
    from scipy.stats import t

    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    n = len(x)
    if n == 0:
        return float('nan'), float('nan'), 0
    if n == 1:
        return float(x[0]), float('nan'), 1
    half = float(t.ppf(0.975, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return float(x.mean()), half, n


def lateral_mae(row: Mapping[str, Any], kind: str) -> float:
    """Mean of the x and y MAE [mm] of one trial ('true' or 'measured')."""
    a, b = row.get(f'{kind}_x_mae_mm'), row.get(f'{kind}_y_mae_mm')
    if a is None or b is None:
        return float('nan')
    return 0.5 * (float(a) + float(b))


SUMMARY_METRICS = {
    'lateral MAE, true [mm]': lambda r: lateral_mae(r, 'true'),
    'lateral MAE, measured [mm]': lambda r: lateral_mae(r, 'measured'),
    'final tip error, true [mm]': lambda r: r.get('true_final_error_mm'),
    'final tip error, measured [mm]': lambda r: r.get('measured_final_error_mm'),
}


def summarize(points: list[dict[str, Any]], rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per point: the parameters, trials, and mean / 95 % CI half width of each metric."""
    out = []
    for i, point in enumerate(points):
        mine = [r for r in rows if r['point'] == i]
        entry: dict[str, Any] = {'point': i, 'parameters': {k: _plain(v) for k, v in point.items()}}
        entry['trials'] = len(mine)
        entry['errors'] = sum(r.get('error') is not None for r in mine)
        for label, fn in SUMMARY_METRICS.items():
            mean, half, n = _ci95([fn(r) for r in mine])
            entry[label] = {'mean': mean, 'ci95': half, 'n': n}
        out.append(entry)
    return out


def plot(spec: SweepSpec, rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """Per swept parameter: errors (true and measured) against it, pooled over the other
    parameters and the trials, with 95 % confidence bands (Student t of the mean)."""
    from needle_bringup.studies.common import plt as get_plt

    plt = get_plt()
    paths = []
    panels = (
        ('lateral MAE', 'lateral MAE, true [mm]', 'lateral MAE, measured [mm]'),
        ('final tip error', 'final tip error, true [mm]', 'final tip error, measured [mm]'),
    )
    for axis in spec.axes:
        col = axis.name
        values = sorted({_key(r[col]) for r in rows}, key=_sort_key)
        numeric = all(_is_number(v) for v in values)
        xs = np.asarray(values, dtype=float) if numeric else np.arange(len(values))
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for ax, (title, true_label, meas_label) in zip(axes, panels, strict=True):
            for label, style in ((true_label, '-o'), (meas_label, '--s')):
                fn = SUMMARY_METRICS[label]
                stats = [_ci95([fn(r) for r in rows if _key(r[col]) == v]) for v in values]
                mean = np.array([s[0] for s in stats])
                half = np.nan_to_num(np.array([s[1] for s in stats]))
                kind = 'true' if 'true' in label else 'measured'
                if numeric and len(values) > 1:
                    ax.plot(xs, mean, style, label=kind)
                    ax.fill_between(xs, mean - half, mean + half, alpha=0.2)
                else:  # categories: no line between them
                    ax.errorbar(xs, mean, yerr=half, fmt=style[-1], capsize=4, label=kind)
            ax.set_title(f'{title} (mean, 95 % CI)')
            ax.set_xlabel(col)
            ax.set_ylabel(f'{title} [mm]')
            ax.grid(alpha=0.3)
            if not numeric:
                ax.set_xticks(xs, [str(v) for v in values], rotation=15)
        axes[0].legend()
        n = len(rows)
        fig.suptitle(f'sweep {spec.name}: {n} trials, {spec.trials} per point')
        fig.tight_layout()
        p = out / f'sweep_{col.replace("/", "_")}.png'
        fig.savefig(p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths


def _key(v: Any) -> Any:
    return tuple(v) if isinstance(v, list) else v


def _sort_key(v: Any) -> tuple:
    return (0, v, '') if _is_number(v) else (1, 0, str(v))


# ------------------------------------------------------------------------------------ command


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from needle_bringup.studies import common

    parser.add_argument('spec', type=Path, help='the sweep spec (YAML; see above)')
    common.add_workers_argument(parser)
    common.add_output_arguments(
        parser,
        out_help='output folder (default results/sweep_<spec name>/); an existing one is resumed',
        plots_help='summary plots',
    )
    parser.add_argument(
        '--check',
        action='store_true',
        help='check the spec and every point, print the plan, run nothing',
    )


def run(args: argparse.Namespace, console: Console) -> int:
    from needle_bringup.studies import common
    from needle_bringup.studies.common import write_json

    spec = load_spec(args.spec)
    points = spec.points()
    out = args.out if args.out is not None else Path('results') / f'sweep_{spec.name}'
    seeds = [spec.trial_seed(k) for k in range(spec.trials)]
    plan = [
        (i, k, seeds[k], trial_id(spec, point, seeds[k]))
        for i, point in enumerate(points)
        for k in range(spec.trials)
    ]
    console.print(
        f'sweep {spec.name}: scenario {spec.scenario.name}, {spec.sample} of {len(points)} '
        f'points x {spec.trials} trials = {len(plan)} trials over '
        + ', '.join(a.name for a in spec.axes)
    )
    if args.check:
        return 0
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise SweepError(f'cannot create output folder {out}: {err.strerror}') from None
    journal_path = out / JOURNAL
    done = read_journal(journal_path)
    todo = [p for p in plan if p[3] not in done]
    if len(todo) < len(plan):
        console.print(f'resuming: {len(plan) - len(todo)} trials already in {journal_path}')
    jobs = [
        SweepJob(apply(spec.scenario, points[i]).with_overrides(seed=s), tid, i, k)
        for i, k, s, tid in todo
    ]
    meta = {tid: (i, k, s) for i, k, s, tid in todo}
    log_lines = not console.is_terminal
    with open(journal_path, 'a', encoding='utf8') as journal, common.executor(args) as ex:
        console.print(f'trials run on: {ex.describe()}')
        counter = itertools.count(len(plan) - len(todo) + 1)

        def record(_i: int, row: dict[str, Any]) -> None:
            i, k, s = meta[row['trial_id']]
            full = {'point': i, 'trial': k, 'seed': s}
            full.update({name: _plain(v) for name, v in points[i].items()})
            full.update(row)
            journal.write(_json_line(full))
            journal.flush()
            done[row['trial_id']] = full
            if log_lines:  # one whole line per trial (batch logs; nothing wraps it)
                sys.stdout.write(
                    f'trial {next(counter)}/{len(plan)}: point {i} trial {k} '
                    f'({row["trial_id"]}): final error {row["true_final_error_mm"]:.3f} mm true, '
                    f'{row["measured_final_error_mm"]:.3f} mm measured'
                    + (f'; error {row["error"]}' if row['error'] else '')
                    + '\n'
                )
                sys.stdout.flush()

        if log_lines:  # not a terminal: the lines above instead of a progress bar
            ex.run(sweep_trial, jobs, spec.seed, on_result=record)
        else:
            with common.progress(console, f'sweep {spec.name}', len(todo)) as advance:
                ex.run(sweep_trial, jobs, spec.seed, on_done=advance, on_result=record)
        common.report_reruns(console, ex)
    rows = [done[tid] for _i, _k, _s, tid in plan]
    columns = [
        'trial_id',
        'point',
        'trial',
        'seed',
        *(a.name for a in spec.axes),
        *METRIC_COLUMNS,
        'end_reason',
        'error',
        'wall_s',
    ]
    files = write_table(rows, out, columns)
    summary = summarize(points, rows)
    result = {
        'sweep': spec.name,
        'scenario': spec.scenario.source,
        'sample': spec.sample,
        'seed': spec.seed,
        'trials_per_point': spec.trials,
        'fixed': {k: _plain(v) for k, v in spec.fixed.items()},
        'parameters': [a.name for a in spec.axes],
        'points': summary,
    }
    write_json(out / 'summary.json', result)
    _print_summary(console, spec, summary)
    if not args.no_plots:
        files += plot(spec, rows, out)
    console.print('wrote: ' + ', '.join(str(f) for f in [*files, out / 'summary.json']))
    for text in sorted({w for r in rows for w in r.get('warnings') or ()}):
        n = sum(text in (r.get('warnings') or ()) for r in rows)
        console.print(f'warning ({n} of {len(rows)} trials): {text}', style='yellow')
    failed = [r for r in rows if r.get('error')]
    if failed:
        console.print(
            f'error: {len(failed)} trial(s) raised; first: point {failed[0]["point"]} trial '
            f'{failed[0]["trial"]}: {failed[0]["error"]}',
            style='red',
        )
        return 1
    return 0


def _print_summary(console: Console, spec: SweepSpec, summary: list[dict[str, Any]]) -> None:
    table = Table(title=f'sweep {spec.name}: mean +- 95 % CI over {spec.trials} trials [mm]')
    for a in spec.axes:
        table.add_column(a.name, overflow='fold')
    for label in SUMMARY_METRICS:
        table.add_column(label.replace(' [mm]', ''), justify='right')
    for entry in summary:
        cells = [str(entry['parameters'][a.name]) for a in spec.axes]
        for label in SUMMARY_METRICS:
            s = entry[label]
            ci = '' if not math.isfinite(s['ci95']) else f' +- {s["ci95"]:.3f}'
            cells.append(f'{s["mean"]:.3f}{ci}')
        table.add_row(*cells)
    console.print(table)
