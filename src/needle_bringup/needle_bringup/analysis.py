"""Metrics of a recorded run: `needle analyze BAG`.

Reads a rosbag2 folder (MCAP) of the node graph with rosbags' AnyReader and
rebuilds the per-tick records of needle_bringup.simulate.run_insertion from the
topics: the true tip (/needle/tip_pose/ground_truth), the desired point (the
first /needle/desired_path rebuilt with needle_planner.plan.path_from_samples
and evaluated with simulate.desired_at, or the latest /needle/target), the
estimate (/needle/tip_estimate), the base angle (/needle/joint_states) and the
controller's state (/needle/controller/state). The ticks kept follow the end
rule of the in-process loop: up to and including the first tick with done = 1
or a tip depth >= the scenario's end depth, and no tick at or beyond the time
limit. Metrics come from needle_bringup.metrics.insertion_metrics, the code the
studies use, so a bag and an in-process run compare array by array.

The scenario is read from <bag>/report/scenario.yaml (written by `needle run`);
without it, only done = 1 ends the record.

Messages are read by the nodes' own rules (needle_plant.codecs): a message that does not
deserialize, breaks its family's rule (non-finite values, wrong joint names, ...) or carries a
stamp off the scenario's tick grid is skipped and counted per topic (``BagAnalysis.skipped``),
as the nodes skip it; the first valid message of a stamp is the tick's.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import yaml
from numpy.typing import NDArray
from rich.console import Console
from rich.table import Table

from needle_bringup.errors import NeedleBringupError
from needle_bringup.metrics import InsertionMetrics, insertion_metrics
from needle_bringup.simulate import TickRecords, desired_at
from needle_plant import codecs
from needle_plant.ticks import tick_index

__all__ = [
    'REPORT_DIR',
    'SCENARIO_FILE',
    'AnalysisError',
    'BagAnalysis',
    'analyze_bag',
    'metrics_table',
    'state_from_values',
]

REPORT_DIR = 'report'
SCENARIO_FILE = 'scenario.yaml'

TOPIC_TRUTH = '/needle/tip_pose/ground_truth'
TOPIC_JOINTS = '/needle/joint_states'
TOPIC_ESTIMATE = '/needle/tip_estimate'
TOPIC_STATE = '/needle/controller/state'
TOPIC_PATH = '/needle/desired_path'
TOPIC_TARGET = '/needle/target'
_TOPICS = (TOPIC_TRUTH, TOPIC_JOINTS, TOPIC_ESTIMATE, TOPIC_STATE, TOPIC_PATH, TOPIC_TARGET)
#: controller/state keys the node adds to the law's JointCommand.state (spec: Messages)
_NODE_STATE_KEYS = ('done', 'watchdog', 'switches')
_CONTROLLER_STATUS = 'needle_controller'


class AnalysisError(NeedleBringupError, ValueError):
    """A bag that cannot be analysed (not a bag, no ground truth, unreadable)."""


@dataclass
class BagAnalysis(TickRecords):
    """Per-tick records of a recorded run (SI): the fields of simulate.TickRecords (as an
    in-process run has them; estimate_m NaN where none was recorded; end_reason 'controller
    done', 'depth reached', 'time limit' or 'bag ended'), and those of the bag.

    Attributes:
        bag: the bag folder.
        done, watchdog, switches: the node's flags per tick (n,).
        controller_types: law name per tick.
        messages: message count per topic in the bag.
        skipped: per topic, messages not used (undecodable, invalid, off the tick grid).
        scenario: the scenario the run was made of (<bag>/report/scenario.yaml), if any.
        estimate_rms_mm: RMS of the lateral (x, y) estimate error vs the truth [mm].
    """

    bag: Path
    done: NDArray[np.float64]
    watchdog: NDArray[np.float64]
    switches: NDArray[np.float64]
    controller_types: list[str]
    messages: dict[str, int] = field(default_factory=dict)
    skipped: dict[str, int] = field(default_factory=dict)
    scenario: dict[str, Any] | None = None
    estimate_rms_mm: float = math.nan

    @property
    def sim_time_s(self) -> float:
        return float(self.t_s[-1]) if self.t_s.size else 0.0

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready summary (no per-tick arrays)."""
        return {
            'bag': str(self.bag),
            'sim_time_s': self.sim_time_s,
            'ticks': int(self.t_s.size),
            'metrics': self.metrics.as_dict(),
            'estimate_rms_mm': self.estimate_rms_mm,
            'end_reason': self.end_reason,
            'messages': dict(self.messages),
            'skipped': dict(self.skipped),
            'controller_types': sorted(set(self.controller_types)),
        }


def state_from_values(values: list[tuple[str, str]]) -> tuple[dict[str, float], dict[str, Any]]:
    """Split DiagnosticStatus key/values into (the law's state, the node's flags).

    Values are repr(float) strings (spec: /needle/controller/state); 'controller_type' is a
    name. Returns floats for the law's items and {'done', 'watchdog', 'switches',
    'controller_type'} separately.
    """
    law: dict[str, float] = {}
    node: dict[str, Any] = {}
    for key, value in values:
        if key == 'controller_type':
            node[key] = str(value)
            continue
        try:
            number = float(value)
        except ValueError:
            continue  # a label that is not a number: not part of the numeric state
        if key in _NODE_STATE_KEYS:
            node[key] = number
        else:
            law[key] = number
    return law, node


def _xyz(p: Any) -> NDArray[np.float64]:
    return np.array([float(p.x), float(p.y), float(p.z)])


def read_scenario_block(bag: Path) -> dict[str, Any] | None:
    """The effective scenario stored by `needle run` in <bag>/report/scenario.yaml, if any."""
    path = Path(bag) / REPORT_DIR / SCENARIO_FILE
    if not path.is_file():
        return None
    try:
        doc = yaml.safe_load(path.read_text('utf8'))
    except (OSError, yaml.YAMLError) as err:
        raise AnalysisError(f'cannot read {path}: {err}') from err
    return doc if isinstance(doc, dict) else None


def _end_settings(doc: dict[str, Any] | None) -> tuple[float, float | None, float | None]:
    """(depth_end_m, time_limit_s, control_period_s) from a stored scenario document."""
    if not doc:
        return 0.0, None, None
    run = (doc.get('needle_run') or {}).get('ros__parameters') or {}
    end = run.get('end') or {}
    control = None
    for section in ('needle_plant', '/**'):
        params = (doc.get(section) or {}).get('ros__parameters') or {}
        if 'control_period_s' in params:
            control = float(params['control_period_s'])
            break
    limit = end.get('time_limit_s')
    return float(end.get('depth_m') or 0.0), None if limit is None else float(limit), control


def _check(topic: str, msg: Any) -> None:
    """Raise codecs.MessageError when `msg` breaks its family's rule (as the nodes read it)."""
    if topic == TOPIC_TRUTH:
        codecs.pose(msg.pose)
    elif topic == TOPIC_JOINTS:
        codecs.joint_state(msg)
    elif topic == TOPIC_ESTIMATE:
        codecs.estimate(msg)
    elif topic == TOPIC_TARGET:
        if not np.all(np.isfinite(_xyz(msg.point))):
            raise codecs.MessageError('target point must be finite')
    elif topic == TOPIC_PATH:
        points = np.array([_xyz(p.pose.position) for p in msg.poses]).reshape(-1, 3)
        if len(points) < 2 or not np.all(np.isfinite(points)):
            raise codecs.MessageError(f'path of {len(points)} poses, need >= 2 finite ones')


def _read(
    bag: Path, dt_ns: int | None = None
) -> tuple[dict[str, list[tuple[int, Any]]], dict[str, int], dict[str, int]]:
    """Deserialize the analysed topics: topic -> [(header stamp ns or log time, msg)], the
    message counts per topic and the skipped ones per topic (module docstring)."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    if not bag.exists():
        raise AnalysisError(f'bag {str(bag)!r} does not exist')
    if bag.is_dir() and not (bag / 'metadata.yaml').is_file():
        raise AnalysisError(
            f'bag {str(bag)!r} has no metadata.yaml (an interrupted recording?); run '
            f"'ros2 bag reindex {bag}' first"
        )
    out: dict[str, list[tuple[int, Any]]] = {t: [] for t in _TOPICS}
    counts: dict[str, int] = {}
    skipped: dict[str, int] = {}
    grid = (TOPIC_TRUTH, TOPIC_JOINTS, TOPIC_ESTIMATE, TOPIC_STATE)
    try:
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
            for conn in reader.connections:
                counts[conn.topic] = counts.get(conn.topic, 0) + int(conn.msgcount)
            wanted = [c for c in reader.connections if c.topic in out]
            for conn, log_ns, raw in reader.messages(connections=wanted):
                topic = conn.topic
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                    _check(topic, msg)
                    header = getattr(msg, 'header', None)
                    stamp = codecs.stamp_ns(header) if header is not None else int(log_ns)
                    if dt_ns and topic in grid:
                        tick_index(stamp, dt_ns)
                except Exception:  # undecodable bytes, a broken rule, a stamp off the grid
                    skipped[topic] = skipped.get(topic, 0) + 1
                    continue
                out[topic].append((stamp, msg))
    except AnalysisError:
        raise
    except Exception as err:  # rosbags raises its own reader errors for broken bags
        raise AnalysisError(f'cannot read bag {str(bag)!r}: {err}') from err
    return out, counts, skipped


def _first_by_stamp(items: list[tuple[int, Any]]) -> dict[int, Any]:
    """stamp -> first message with it (lockstep resends repeat a stamp; consumers dedupe)."""
    out: dict[int, Any] = {}
    for stamp, msg in items:
        out.setdefault(stamp, msg)
    return out


def _desired_path(items: list[tuple[int, Any]]):
    if not items:
        return None
    from needle_planner.plan import path_from_samples

    msg = items[0][1]
    if not msg.poses:
        return None
    points = np.array([_xyz(p.pose.position) for p in msg.poses])
    stamps = np.array([codecs.stamp_ns(p.header) * 1e-9 for p in msg.poses])
    # Depth-parametrised paths carry zero stamps; time-parametrised ones the path time.
    return path_from_samples(points, stamps if np.any(stamps != 0.0) else None)


def analyze_bag(path: str | Path) -> BagAnalysis:
    """Per-tick records and metrics of a recorded run (see the module docstring).

    Raises:
        AnalysisError: not a readable bag, or no ground-truth tip poses in it.
    """
    bag = Path(path)
    doc = read_scenario_block(bag)
    depth_end, time_limit, control = _end_settings(doc)
    dt_ns = round(control * 1e9) if control else None
    topics, counts, skipped = _read(bag, dt_ns)
    truth = _first_by_stamp(topics[TOPIC_TRUTH])
    if not truth:
        raise AnalysisError(f'bag {str(bag)!r} has no {TOPIC_TRUTH} messages')
    joints = _first_by_stamp(topics[TOPIC_JOINTS])
    estimates = _first_by_stamp(topics[TOPIC_ESTIMATE])
    states = _first_by_stamp(topics[TOPIC_STATE])
    targets = sorted(topics[TOPIC_TARGET], key=lambda item: item[0])
    path_obj = _desired_path(topics[TOPIC_PATH])
    ticks = sorted(truth)
    if states:  # a tick is complete when its command (and state) went out
        last = max(states)
        ticks = [k for k in ticks if k <= last]
    if time_limit is not None:
        if control is None and len(ticks) > 1:
            control = (ticks[1] - ticks[0]) * 1e-9
        if control:
            n_max = math.ceil(time_limit / control)  # as simulate.run_insertion
            ticks = ticks[:n_max]
    ts, tips, des, des_meas, ests, rots, modes, laws = [], [], [], [], [], [], [], []
    done, watchdog, switches, types = [], [], [], []
    end_reason = 'bag ended'
    target_i = -1
    for stamp in ticks:
        t = stamp * 1e-9
        p = _xyz(truth[stamp].pose.position)
        while target_i + 1 < len(targets) and targets[target_i + 1][0] <= stamp:
            target_i += 1
        if targets and target_i < 0:
            target_i = 0  # a latched target stamped after the first tick: the target all along
        desired = _xyz(targets[target_i][1].point) if targets else desired_at(path_obj, t, p[2])
        est = estimates.get(stamp)
        js = joints.get(stamp)
        law: dict[str, float] = {}
        node: dict[str, Any] = {}
        if stamp in states:
            status = [s for s in states[stamp].status if s.name == _CONTROLLER_STATUS]
            if status:
                law, node = state_from_values([(kv.key, kv.value) for kv in status[0].values])
        est_p = _xyz(est.pose.pose.position) if est is not None else np.full(3, math.nan)
        ts.append(t)
        tips.append(p)
        des.append(np.asarray(desired, dtype=float))
        # what the papers measured: the estimate against the desired point at its own depth
        if targets:
            des_meas.append(np.asarray(desired, dtype=float))
        elif np.all(np.isfinite(est_p)):
            des_meas.append(np.asarray(desired_at(path_obj, t, est_p[2]), dtype=float))
        else:
            des_meas.append(np.full(3, math.nan))
        ests.append(est_p)
        rots.append(float(js.position[1]) if js is not None and len(js.position) > 1 else math.nan)
        modes.append(law.get('mode', math.nan))
        laws.append(law)
        done.append(node.get('done', 0.0))
        watchdog.append(node.get('watchdog', 0.0))
        switches.append(node.get('switches', 0.0))
        types.append(node.get('controller_type', ''))
        if node.get('done', 0.0) >= 0.5:
            end_reason = 'controller done'
            break
        if depth_end > 0.0 and p[2] >= depth_end:
            end_reason = 'depth reached'
            break
    else:
        if time_limit is not None and control and len(ticks) == math.ceil(time_limit / control):
            end_reason = 'time limit'
    tip = np.asarray(tips)
    desired_arr = np.asarray(des)
    est_arr = np.asarray(ests)
    rot = np.asarray(rots)
    rot_for_metrics = rot[np.isfinite(rot)]
    metrics = insertion_metrics(
        tip,
        desired_arr,
        target_m=desired_arr[-1] if targets else None,
        rotation_rad=rot_for_metrics,
        modes=np.asarray(modes),
        estimate_m=est_arr,
        desired_measured_m=np.asarray(des_meas),
    )
    # Lateral (x, y) only: an ultrasound estimate sits at the probe plane, a lag behind the tip.
    ok = np.all(np.isfinite(est_arr), axis=1)
    est_rms = (
        float(np.sqrt(np.mean(np.sum((est_arr[ok, :2] - tip[ok, :2]) ** 2, axis=1))) * 1e3)
        if np.any(ok)
        else math.nan
    )
    return BagAnalysis(
        bag=bag,
        t_s=np.asarray(ts),
        tip_m=tip,
        desired_m=desired_arr,
        estimate_m=est_arr,
        rotation_rad=rot,
        modes=np.asarray(modes, dtype=float),
        states=laws,
        done=np.asarray(done),
        watchdog=np.asarray(watchdog),
        switches=np.asarray(switches),
        controller_types=types,
        target_m=desired_arr[-1] if targets else None,
        metrics=metrics,
        end_reason=end_reason,
        messages=counts,
        skipped=skipped,
        scenario=doc,
        estimate_rms_mm=est_rms,
    )


class RunSummary(Protocol):
    """What :func:`metrics_table` reads: a BagAnalysis, or `needle run --in-process`'s view."""

    @property
    def bag(self) -> Path: ...
    @property
    def end_reason(self) -> str: ...
    @property
    def sim_time_s(self) -> float: ...
    @property
    def metrics(self) -> InsertionMetrics: ...
    @property
    def estimate_rms_mm(self) -> float: ...
    @property
    def t_s(self) -> NDArray[np.float64]: ...


def metrics_table(result: RunSummary, paper: dict[str, Any] | None = None) -> Table:
    """A rich table of the Fallahi Table 2 columns per axis and the final tip error [mm]."""
    table = Table(title=f'{result.bag.name}: {result.end_reason} after {result.sim_time_s:.2f} s')
    table.add_column('axis')
    for col in ('MAE', 'std', 'RMSE', 'max', 'mean'):
        table.add_column(f'{col} [mm]', justify='right')
    met = result.metrics
    for axis in ('x', 'y'):
        m = getattr(met, axis)
        row = (m.mae_mm, m.std_mm, m.rmse_mm, m.max_mm, m.mean_mm)
        table.add_row(f'{axis} true', *(f'{v:.3f}' for v in row))
        meas = getattr(met, f'measured_{axis}')
        if meas is not None:
            row = (meas.mae_mm, meas.std_mm, meas.rmse_mm, meas.max_mm, meas.mean_mm)
            table.add_row(f'{axis} measured', *(f'{v:.3f}' for v in row))
        ref = (paper or {}).get(axis)
        if isinstance(ref, list) and len(ref) == 4:
            # the paper's |mean| implied by RMSE^2 = mean^2 + std^2
            implied = math.sqrt(max(float(ref[2]) ** 2 - float(ref[1]) ** 2, 0.0))
            table.add_row(f'{axis} paper', *(f'{float(v):.2f}' for v in ref), f'|{implied:.2f}|')
    final = f'{met.final_error_mm:.3f} true, {met.final_measured_error_mm:.3f} measured'
    if paper and 'tip_error_mm' in paper:
        final += f' (paper {float(paper["tip_error_mm"]):.2f}, filtered)'
    table.caption = (
        f'final tip error {final} mm; lateral estimate RMS error {result.estimate_rms_mm:.3f} mm; '
        f'total rotation {math.degrees(result.metrics.total_rotation_rad):.0f} deg; '
        f'{result.metrics.mode_switches} mode switches; {result.t_s.size} ticks'
    )
    return table


# --------------------------------------------------------------------------------- CLI


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', type=Path, help='bag folder recorded by `needle run` (or any run)')
    parser.add_argument('--json', type=Path, metavar='FILE', help='also write the results as JSON')
    parser.add_argument(
        '--no-plots', action='store_true', help='skip the PNG plots (default: <bag>/report/)'
    )


def run(args: argparse.Namespace, console: Console) -> dict[str, Any]:
    """`needle analyze BAG`."""
    from needle_bringup.studies.common import write_json

    result = analyze_bag(args.bag)
    paper = None
    if result.scenario:
        run_block = (result.scenario.get('needle_run') or {}).get('ros__parameters') or {}
        paper = run_block.get('paper')
    console.print(metrics_table(result, paper))
    if result.skipped:
        console.print(
            'skipped (undecodable, invalid or off the tick grid): '
            + ', '.join(f'{t} {n}' for t, n in sorted(result.skipped.items())),
            style='yellow',
        )
    from needle_bringup.foxglove.hints import open_hint

    console.print(open_hint(Path(args.bag)))
    out = result.as_dict()
    if paper is not None:
        out['paper'] = paper
    if not args.no_plots:
        from needle_bringup import plots

        files = plots.write_plots(result, Path(args.bag) / REPORT_DIR)
        out['plots'] = [str(p) for p in files]
        console.print('plots: ' + ', '.join(out['plots']))
    if args.json:
        write_json(args.json, out)
        console.print(f'json: {args.json}')
    return out
