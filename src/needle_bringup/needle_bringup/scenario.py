"""Scenarios of `needle run`: one ROS 2 params YAML per run of the node graph.

A scenario file (``needle_bringup/scenarios/<name>.yaml``) is a plain ROS 2
parameters file: a ``/**`` section (use_sim_time, control_period_s,
frame_period_s, seed: parameters every node that declares them shares), one
section per node (needle_plant, needle_imager, needle_tracker, needle_planner,
needle_controller) and the orchestration block as the params section of a node
that never exists::

    needle_run:
      ros__parameters:
        description: one line
        nodes: [needle_planner, needle_controller, needle_tracker, needle_plant]
        seed: 0
        pacing: max            # or realtime (with realtime_factor)
        realism: ideal         # or lab: the set-up's disturbances (needle_bringup.realism)
        end: {depth_m: 0.14, time_limit_s: 91.0, controller_done: false}
        paper: {source: ..., <reference numbers>}

So the same file works with ``--params-file`` on a real ROS 2 machine (the
nodes ignore what they do not declare). :func:`load_scenario` reads it,
:meth:`Scenario.validate` runs every node package's own ``params.validate``
on the merged sections before anything starts and checks that the nodes agree
with each other (same tick grid and seed, the controller gets what its law
needs), and :meth:`Scenario.write_params_file` writes the effective file the
node processes are started with.
"""

from __future__ import annotations

import copy
import importlib
import importlib.resources
import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TypeGuard

import yaml

from needle_bringup.errors import NeedleBringupError

__all__ = [
    'DEFAULT_SCENARIO',
    'GLOBAL_SECTION',
    'NODE_SECTIONS',
    'RUN_SECTION',
    'EndRule',
    'Scenario',
    'ScenarioError',
    'list_scenarios',
    'load_scenario',
    'parse_rate',
    'refuse_unknown_keys',
    'scenario_descriptions',
]

DEFAULT_SCENARIO = 'fallahi_case1'
GLOBAL_SECTION = '/**'
RUN_SECTION = 'needle_run'
PARAMS_KEY = 'ros__parameters'
#: node name -> (params module, validate function, PARAMETERS table), per /tmp contract §Parameters
_VALIDATORS: dict[str, tuple[str, str, str]] = {
    'needle_plant': ('needle_plant.params', 'validate', 'PARAMETERS'),
    'needle_imager': ('needle_tracker.params', 'validate_imager', 'IMAGER_PARAMETERS'),
    'needle_tracker': ('needle_tracker.params', 'validate_tracker', 'TRACKER_PARAMETERS'),
    'needle_planner': ('needle_planner.params', 'validate', 'PARAMETERS'),
    'needle_controller': ('needle_controller.params', 'validate', 'PARAMETERS'),
}
NODE_SECTIONS: tuple[str, ...] = tuple(_VALIDATORS)
#: node name -> module run with `python -m` (the console scripts have the same targets)
NODE_MODULES: dict[str, str] = {
    'needle_plant': 'needle_plant.plant_node',
    'needle_imager': 'needle_tracker.imager_node',
    'needle_tracker': 'needle_tracker.tracker_node',
    'needle_planner': 'needle_planner.planner_node',
    'needle_controller': 'needle_controller.controller_node',
}
#: parameters every ROS node has; never passed to the package validators
ROS_PARAMETERS = frozenset({'use_sim_time'})
PACINGS = ('max', 'realtime')
#: parameters several nodes declare that must agree (tick grid, seed, the imager's geometry
#: that the tracker needs to read its images)
SHARED_PARAMETERS = (
    'control_period_s',
    'frame_period_s',
    'seed',
    'probe_lag_m',
    'needle_diameter_m',
    'width_px',
    'height_px',
    'pixel_spacing_m',
    'em_coil_offset_m',
)
_RUN_KEYS = frozenset(
    {'description', 'nodes', 'seed', 'pacing', 'realtime_factor', 'end', 'paper', 'realism'}
)
_END_KEYS = frozenset({'depth_m', 'time_limit_s', 'controller_done'})
#: end rule bounds: the plant's largest depth (needle_plant.params) and a day of sim time
MAX_END_DEPTH_M = 10.0
MAX_TIME_LIMIT_S = 1e6
# Rucker's law needs the full tip pose (Rucker eq. (2) uses R); these feedbacks give it.
_FULL_POSE_FEEDBACKS = ('em', 'ground_truth')


class ScenarioError(NeedleBringupError, ValueError):
    """A scenario that cannot run: unknown name, bad structure, bad or inconsistent values."""


@dataclass(frozen=True)
class EndRule:
    """When a run ends (whichever comes first).

    Attributes:
        depth_m: the true tip depth that ends the insertion [m] (0: no depth end).
        time_limit_s: simulated time limit [s].
        controller_done: end when the controller reports done=1 (Rucker e_z <= 0).
    """

    depth_m: float
    time_limit_s: float
    controller_done: bool

    def as_dict(self) -> dict[str, Any]:
        return {
            'depth_m': self.depth_m,
            'time_limit_s': self.time_limit_s,
            'controller_done': self.controller_done,
        }


@dataclass(frozen=True)
class Scenario:
    """A loaded scenario (not yet validated against the node packages: see :meth:`validate`).

    Attributes:
        name: scenario name (file stem).
        source: where it was read from.
        description: one line for people.
        nodes: node names to start, in start order.
        seed: seed of every stochastic node.
        pacing: 'max' (lockstep) or 'realtime'.
        realtime_factor: sim seconds per wall second with realtime pacing.
        end: the end rule.
        paper: reference numbers of the paper this scenario reproduces, with 'source'.
        realism: 'ideal' or 'lab' (needle_bringup.realism): the lab preset's node parameters
            go under the node sections (a section's own value of such a parameter wins).
        global_params: the ``/**`` section (flat dotted names).
        sections: node name -> its own section (flat dotted names), as in the file.
    """

    name: str
    source: str
    description: str
    nodes: tuple[str, ...]
    seed: int
    pacing: str
    realtime_factor: float
    end: EndRule
    paper: dict[str, Any] = field(default_factory=dict)
    global_params: dict[str, Any] = field(default_factory=dict)
    sections: dict[str, dict[str, Any]] = field(default_factory=dict)
    realism: str = 'ideal'

    # ----------------------------------------------------------------------------- overrides

    def with_overrides(
        self,
        *,
        seed: int | None = None,
        pacing: str | None = None,
        realtime_factor: float | None = None,
        realism: str | None = None,
    ) -> Scenario:
        """A copy with the run's command-line overrides (seed, pacing / rate, realism)."""
        out = self
        if realism is not None:
            out = replace(out, realism=_check_realism(realism))
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
                raise ScenarioError(f'seed must be an integer >= 0, got {seed!r}')
            out = replace(out, seed=seed)
        if pacing is not None:
            if pacing not in PACINGS:
                raise ScenarioError(f'pacing must be one of {", ".join(PACINGS)}, got {pacing!r}')
            out = replace(out, pacing=pacing)
        if realtime_factor is not None:
            _check_factor(realtime_factor)
            out = replace(out, realtime_factor=float(realtime_factor))
        return out

    # ----------------------------------------------------------------------------- params

    def node_params(self, node: str) -> dict[str, Any]:
        """Effective parameters given to `node`: ``/**`` keys the node declares, its own
        section over them, then what the orchestration block decides (seed, pacing, end).

        Values are coerced to the declared default's type where rcl would refuse the file
        (an integer written for a double parameter). Needs the node package's params module.
        """
        if node not in NODE_SECTIONS:
            raise ScenarioError(f'unknown node {node!r}; valid: {", ".join(NODE_SECTIONS)}')
        table = _parameters(node)
        merged: dict[str, Any] = {
            k: v for k, v in self.global_params.items() if k in table and k not in ROS_PARAMETERS
        }
        merged.update(self._realism_params(node))
        merged.update(self.sections.get(node, {}))
        if 'seed' in table:
            merged['seed'] = self.seed
        if node == 'needle_plant':
            merged['pacing'] = self.pacing
            if self.pacing == 'realtime' or 'realtime_factor' in merged:
                merged['realtime_factor'] = self.realtime_factor
            for key, value in (
                ('depth_end_m', self.end.depth_m),
                ('duration_s', self.end.time_limit_s),
            ):
                given = merged.get(key)
                if given is not None and _number(given) and not math.isclose(given, value):
                    raise ScenarioError(
                        f'{self.name}: needle_plant.{key} = {given} disagrees with '
                        f'needle_run.end ({key}: {value}); set it in needle_run.end only'
                    )
                merged[key] = value
        return {k: _coerce(v, table[k][0]) if k in table else v for k, v in merged.items()}

    def _realism_params(self, node: str) -> dict[str, Any]:
        """The realism preset's parameters of `node` (the set-up from the plant's tissue)."""
        if self.realism == 'ideal':
            return {}
        from needle_bringup.realism import RealismError, preset

        tissue = self.sections.get('needle_plant', {}).get('tissue', 'fallahi_tissue1')
        try:
            return dict(preset(self.realism, str(tissue)).get(node, {}))
        except RealismError as err:
            raise ScenarioError(f'{self.name}: realism {self.realism!r}: {err}') from err

    def validate(self) -> dict[str, dict[str, Any]]:
        """Run every listed node's package validator, then the cross-node checks.

        Returns:
            node name -> its validated parameters (defaults filled in).

        Raises:
            ScenarioError: the first problem, naming the node, parameter, value and limit.
        """
        known: set[str] = set()
        for node in self.nodes:
            known.update(_parameters(node))
        for section, params in ((GLOBAL_SECTION, self.global_params), *self.sections.items()):
            value = params.get('use_sim_time', False)
            if not isinstance(value, bool):
                raise ScenarioError(
                    f'{self.name}: {section}.use_sim_time must be true or false, got {value!r}'
                )
        for key in self.global_params:
            if key not in known and key not in ROS_PARAMETERS:
                raise ScenarioError(
                    f'{self.name}: {GLOBAL_SECTION} parameter {key!r} is declared by none of '
                    f'the nodes {", ".join(self.nodes)}'
                )
        validated: dict[str, dict[str, Any]] = {}
        for node in self.nodes:
            func = _VALIDATORS[node][1]
            params = self.node_params(node)
            try:
                validated[node] = dict(getattr(_params_module(node), func)(params))
            except ValueError as err:
                raise ScenarioError(f'{self.name}: {node}: {err}') from err
        _cross_check(self, validated)
        return validated

    def params_document(self) -> dict[str, Any]:
        """The effective ROS 2 params document: node sections only, overrides applied.

        The plant gets autostart: false (the orchestrator starts it once everything is
        matched); every node gets use_sim_time: true (the plant publishes /clock).
        """
        doc: dict[str, Any] = {}
        for node in self.nodes:
            params = self.node_params(node)
            params['use_sim_time'] = True
            if node == 'needle_plant':
                params['autostart'] = False
            doc[node] = {PARAMS_KEY: _nest(params)}
        return doc

    def write_params_file(self, path: str | Path) -> Path:
        """Write :meth:`params_document` as YAML (the nodes' --params-file); returns the path."""
        return _write_yaml(Path(path), self.params_document())

    def run_block(self) -> dict[str, Any]:
        """The needle_run block with the overrides applied."""
        return {
            'description': self.description,
            'nodes': list(self.nodes),
            'seed': self.seed,
            'pacing': self.pacing,
            'realtime_factor': self.realtime_factor,
            'realism': self.realism,
            'end': self.end.as_dict(),
            'paper': copy.deepcopy(self.paper),
        }

    def document(self) -> dict[str, Any]:
        """The whole effective scenario (what <bag>/report/scenario.yaml stores)."""
        doc: dict[str, Any] = {}

        def effective(params: dict[str, Any], node: str = '') -> dict[str, Any]:
            out = dict(params)
            if 'seed' in out:
                out['seed'] = self.seed
            if node == 'needle_plant' and 'pacing' in out:
                out['pacing'] = self.pacing
            return _nest(out)

        if self.global_params:
            doc[GLOBAL_SECTION] = {PARAMS_KEY: effective(self.global_params)}
        for node in NODE_SECTIONS:
            if node in self.sections:
                doc[node] = {PARAMS_KEY: effective(self.sections[node], node)}
        doc[RUN_SECTION] = {PARAMS_KEY: {'name': self.name, **self.run_block()}}
        return doc

    def write_scenario_file(self, path: str | Path) -> Path:
        """Write :meth:`document` as YAML; :func:`load_scenario` reads it back."""
        return _write_yaml(Path(path), self.document())


# --------------------------------------------------------------------------------- loading


def _scenario_dir():
    return importlib.resources.files('needle_bringup').joinpath('scenarios')


def list_scenarios() -> list[str]:
    """Names of the scenarios shipped with needle_bringup, sorted."""
    folder = _scenario_dir()
    return sorted(p.name[: -len('.yaml')] for p in folder.iterdir() if p.name.endswith('.yaml'))


def scenario_descriptions() -> list[tuple[str, str]]:
    """(name, description) of every shipped scenario."""
    out = []
    for name in list_scenarios():
        try:
            out.append((name, load_scenario(name).description))
        except ScenarioError as err:
            out.append((name, f'(cannot load: {err})'))
    return out


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A scenario by name (shipped in needle_bringup/scenarios) or by path to a YAML file.

    Raises:
        ScenarioError: unknown name (the message lists the available ones), unreadable file,
            or a structure that is not a scenario (naming the section or key).
    """
    text_arg = str(name_or_path)
    path = Path(text_arg)
    if isinstance(name_or_path, Path) or text_arg.endswith(('.yaml', '.yml')) or '/' in text_arg:
        if not path.is_file():
            raise ScenarioError(f'scenario file {text_arg!r} does not exist')
        try:
            text = path.read_text('utf8')
        except OSError as err:
            raise ScenarioError(f'cannot read scenario file {text_arg!r}: {err.strerror}') from err
        return parse_scenario(text, name=path.stem, source=str(path))
    available = list_scenarios()
    if text_arg not in available:
        raise ScenarioError(
            f'unknown scenario {text_arg!r}; available: {", ".join(available)} '
            '(or give the path of a scenario .yaml file)'
        )
    resource = _scenario_dir().joinpath(f'{text_arg}.yaml')
    return parse_scenario(resource.read_text('utf8'), name=text_arg, source=str(resource))


def parse_scenario(text: str, *, name: str, source: str = '<text>') -> Scenario:
    """Parse scenario YAML text (see the module docstring for the layout)."""
    try:
        doc = yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
    except yaml.YAMLError as err:
        raise ScenarioError(f'{source}: not valid YAML: {err}') from err
    if not isinstance(doc, dict):
        raise ScenarioError(f'{source}: the top level must be a map of sections, got {doc!r}')
    global_params: dict[str, Any] = {}
    sections: dict[str, dict[str, Any]] = {}
    run: dict[str, Any] | None = None
    for raw_key, body in doc.items():
        key = str(raw_key)
        section = key if key == GLOBAL_SECTION else key.lstrip('/')
        if section not in (GLOBAL_SECTION, RUN_SECTION, *NODE_SECTIONS):
            raise ScenarioError(
                f'{source}: unknown section {key!r}; valid: {GLOBAL_SECTION}, '
                f'{", ".join(NODE_SECTIONS)}, {RUN_SECTION}'
            )
        if not isinstance(body, dict):
            raise ScenarioError(
                f'{source}: section {key!r} must be a map with one {PARAMS_KEY} map, got {body!r}'
            )
        if set(body) != {PARAMS_KEY}:
            others = sorted(str(k) for k in set(body) - {PARAMS_KEY})
            raise ScenarioError(
                f'{source}: section {key!r} must hold exactly one {PARAMS_KEY} map'
                + (f'; unknown key(s) {others}' if others else f'; {PARAMS_KEY} is missing')
            )
        params = body[PARAMS_KEY] or {}
        if not isinstance(params, dict):
            raise ScenarioError(f'{source}: {key}.{PARAMS_KEY} must be a map, got {params!r}')
        if section == RUN_SECTION:
            run = params
        elif section == GLOBAL_SECTION:
            global_params = _flatten(params)
        else:
            sections[section] = _flatten(params)
    if run is None:
        raise ScenarioError(f'{source}: no {RUN_SECTION} section (description, nodes, end, ...)')
    return _scenario_from_run(run, name, source, global_params, sections)


def refuse_unknown_keys(
    doc: Mapping[Any, Any],
    valid: Sequence[str],
    where: str,
    error: type[Exception],
    *,
    accepted: Collection[str] = (),
) -> None:
    """Refuse the keys of the YAML map `doc` that are neither in `valid` nor in `accepted`.

    Raises:
        error: '<where>: unknown key(s) [<the unknown keys, sorted>]; valid: <valid, in the
            order given>' (the keys in `accepted` are taken but not listed).
    """
    unknown = sorted((k for k in doc if k not in valid and k not in accepted), key=str)
    if unknown:
        raise error(f'{where}: unknown key(s) {unknown}; valid: {", ".join(valid)}')


def _scenario_from_run(
    run: dict[str, Any],
    name: str,
    source: str,
    global_params: dict[str, Any],
    sections: dict[str, dict[str, Any]],
) -> Scenario:
    where = f'{source}: {RUN_SECTION}'
    refuse_unknown_keys(run, sorted(_RUN_KEYS), where, ScenarioError, accepted=('name',))
    nodes = run.get('nodes')
    if not isinstance(nodes, list) or not nodes or not all(isinstance(n, str) for n in nodes):
        raise ScenarioError(f'{where}.nodes must be a non-empty list of node names, got {nodes!r}')
    bad = [n for n in nodes if n not in NODE_SECTIONS]
    if bad:
        raise ScenarioError(
            f'{where}.nodes: unknown node(s) {bad}; valid: {", ".join(NODE_SECTIONS)}'
        )
    if len(set(nodes)) != len(nodes):
        raise ScenarioError(f'{where}.nodes lists a node twice: {nodes}')
    if 'needle_plant' not in nodes:
        raise ScenarioError(f'{where}.nodes must include needle_plant (it owns the clock): {nodes}')
    extra = sorted(set(sections) - set(nodes))
    if extra:
        raise ScenarioError(
            f'{where}: section(s) {extra} given but not in nodes {nodes}; add them to nodes or '
            'remove the sections'
        )
    seed = run.get('seed', global_params.get('seed', 0))
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f'{where}.seed must be an integer >= 0, got {seed!r}')
    pacing = run.get('pacing', 'max')
    if pacing not in PACINGS:
        raise ScenarioError(f'{where}.pacing must be one of {", ".join(PACINGS)}, got {pacing!r}')
    # The run block decides seed and pacing (the command line overrides them there); a section
    # saying otherwise would be silently overridden, so it is refused.
    for section, params in (('/**', global_params), *sections.items()):
        if 'seed' in params and params['seed'] != seed:
            raise ScenarioError(
                f'{source}: {section}.seed = {params["seed"]!r} disagrees with '
                f'{RUN_SECTION}.seed = {seed}; one seed drives every node'
            )
    plant_pacing = sections.get('needle_plant', {}).get('pacing')
    if plant_pacing is not None and plant_pacing != pacing:
        raise ScenarioError(
            f'{source}: needle_plant.pacing = {plant_pacing!r} disagrees with '
            f'{RUN_SECTION}.pacing = {pacing!r}; set it in {RUN_SECTION} only'
        )
    factor = run.get('realtime_factor', 1.0)
    _check_factor(factor, where=f'{where}.realtime_factor')
    end_doc = run.get('end')
    if not isinstance(end_doc, dict):
        raise ScenarioError(f'{where}.end must be a map with {", ".join(sorted(_END_KEYS))}')
    refuse_unknown_keys(end_doc, sorted(_END_KEYS), f'{where}.end', ScenarioError)
    depth = end_doc.get('depth_m', 0.0)
    if not _number(depth) or not (math.isfinite(depth) and 0.0 <= depth <= MAX_END_DEPTH_M):
        raise ScenarioError(
            f'{where}.end.depth_m must be a number in [0, {MAX_END_DEPTH_M}] m, got {depth!r}'
        )
    limit = end_doc.get('time_limit_s')
    if not _number(limit) or not (math.isfinite(limit) and 0.0 < limit <= MAX_TIME_LIMIT_S):
        raise ScenarioError(
            f'{where}.end.time_limit_s must be a number in (0, {MAX_TIME_LIMIT_S:g}] s, '
            f'got {limit!r}'
        )
    done = end_doc.get('controller_done', False)
    if not isinstance(done, bool):
        raise ScenarioError(f'{where}.end.controller_done must be true or false, got {done!r}')
    if done and 'needle_controller' not in nodes:
        raise ScenarioError(f'{where}.end.controller_done is true but needle_controller is not run')
    paper = run.get('paper', {}) or {}
    if not isinstance(paper, dict):
        raise ScenarioError(f'{where}.paper must be a map of reference numbers, got {paper!r}')
    _check_paper(paper, f'{where}.paper')
    description = run.get('description', '')
    if not isinstance(description, str):
        raise ScenarioError(f'{where}.description must be a string, got {description!r}')
    try:
        realism = _check_realism(run.get('realism', 'ideal'))
    except ScenarioError as err:
        raise ScenarioError(f'{where}.realism: {err}') from None
    return Scenario(
        name=name,
        source=source,
        description=description.strip(),
        nodes=tuple(nodes),
        seed=seed,
        pacing=pacing,
        realtime_factor=float(factor),
        end=EndRule(float(depth), float(limit), done),
        paper=paper,
        global_params=global_params,
        sections=sections,
        realism=realism,
    )


def _check_realism(name: Any) -> str:
    from needle_bringup.realism import REALISMS

    if not isinstance(name, str) or name not in REALISMS:
        raise ScenarioError(f'realism must be one of {", ".join(REALISMS)}, got {name!r}')
    return name


#: the paper block's numbers are the papers' figures (mm, deg, ...): anything beyond this is
#: a corrupted file, not a figure
MAX_PAPER_VALUE = 1e6
_PAPER_TEXT_KEYS = ('source', 'note', 'columns')
_PAPER_NUMBER_KEYS = (
    'x',
    'y',
    'tip_error_mm',
    'mean_tip_error_mm',
    'target_mm',
    'target_displacement_mm',
    'max_path_curvature_fraction',
    'initial_misalignment_deg',
    'curvature_fraction_at_error_growth',
)


def _check_paper(block: dict[str, Any], where: str) -> None:
    """The paper block: reference figures for the printed tables (numbers or lists of numbers
    within +-MAX_PAPER_VALUE under the number keys, text under the text keys)."""
    refuse_unknown_keys(block, _PAPER_TEXT_KEYS + _PAPER_NUMBER_KEYS, where, ScenarioError)
    for key, value in block.items():
        if key in _PAPER_TEXT_KEYS:
            texts = value if isinstance(value, list) else [value]
            if not all(isinstance(v, str) for v in texts):
                raise ScenarioError(f'{where}.{key} must be text, got {value!r}')
            continue
        numbers = value if isinstance(value, list) else [value]
        for v in numbers:
            if not _number(v) or not (math.isfinite(v) and abs(v) <= MAX_PAPER_VALUE):
                raise ScenarioError(
                    f'{where}.{key} must be a number or a list of numbers (|value| <= '
                    f'{MAX_PAPER_VALUE:g}), got {value!r}'
                )


def parse_rate(text: str) -> tuple[str, float | None]:
    """`--rate` text -> (pacing, realtime_factor): 'max', 'realtime' (factor 1) or a number N > 0
    (realtime pacing, N sim seconds per wall second)."""
    value = str(text).strip().lower()
    if value == 'max':
        return 'max', None
    if value == 'realtime':
        return 'realtime', 1.0
    try:
        factor = float(value)
    except ValueError:
        raise ScenarioError(
            f"--rate must be 'max', 'realtime' or a number > 0, got {text!r}"
        ) from None
    if not (math.isfinite(factor) and factor > 0.0):
        raise ScenarioError(f"--rate must be 'max', 'realtime' or a number > 0, got {text!r}")
    return 'realtime', factor


# --------------------------------------------------------------------------------- checks


def _cross_check(sc: Scenario, v: dict[str, dict[str, Any]]) -> None:
    """What no single node can check: the nodes agree with each other."""
    from needle_plant.ticks import frames_per_tick

    where = sc.name
    for key in SHARED_PARAMETERS:
        values = {node: params[key] for node, params in v.items() if key in params}
        if len({repr(x) for x in values.values()}) > 1:
            listing = ', '.join(f'{node}={val!r}' for node, val in values.items())
            raise ScenarioError(
                f'{where}: {key} must be the same in every node that declares it (one tick '
                f'grid, one seed, one image geometry), got {listing}; set it once in '
                f'{GLOBAL_SECTION}'
            )
    control = next((p['control_period_s'] for p in v.values() if 'control_period_s' in p), None)
    frame = next((p['frame_period_s'] for p in v.values() if 'frame_period_s' in p), None)
    if control is not None and frame is not None:
        try:
            frames_per_tick(control, frame)
        except ValueError as err:
            raise ScenarioError(f'{where}: {err}') from err
    plant = v['needle_plant']
    limit = plant.get('depth_limit_m')
    if sc.end.depth_m > 0.0 and limit is not None and sc.end.depth_m > limit:
        raise ScenarioError(
            f'{where}: needle_run.end.depth_m = {sc.end.depth_m} m is beyond the plant safety '
            f'limit depth_limit_m = {limit} m'
        )
    tracker = v.get('needle_tracker')
    if tracker is not None and tracker.get('feedback') == 'ultrasound' and 'needle_imager' not in v:
        raise ScenarioError(
            f"{where}: needle_tracker feedback 'ultrasound' needs the needle_imager node "
            f'in needle_run.nodes (got {", ".join(sc.nodes)})'
        )
    ctrl = v.get('needle_controller')
    if ctrl is None:
        return
    for needed, role in (('needle_tracker', 'tip estimates'), ('needle_planner', 'path / target')):
        if needed not in v:
            raise ScenarioError(
                f'{where}: needle_controller needs {needed} ({role}) in needle_run.nodes '
                f'(got {", ".join(sc.nodes)})'
            )
    assert tracker is not None  # the controller needs the tracker: checked just above
    law = ctrl['controller_type']  # the validator filled the default in
    planner = v['needle_planner']
    from needle_controller.base import missing_requirement
    from needle_controller.registry import CONTROLLERS

    feedback = tracker.get('feedback')
    why = missing_requirement(
        law,
        CONTROLLERS[law].requires,
        has_path=planner.get('path') != 'none',
        has_target=bool(list(planner.get('target_m') or [])),
        has_orientation=feedback in _FULL_POSE_FEEDBACKS
        or (feedback == 'ultrasound' and bool(tracker.get('orientation'))),
    )
    if why is not None:
        raise ScenarioError(
            f'{where}: controller_type {why} (needle_planner path {planner.get("path")!r}, '
            f'target_m {list(planner.get("target_m") or [])}; needle_tracker feedback '
            f'{feedback!r}, orientation {tracker.get("orientation")})'
        )


# --------------------------------------------------------------------------------- helpers


def _params_module(node: str):
    module, _, _ = _VALIDATORS[node]
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise ScenarioError(
            f'cannot validate {node}: its parameter module {module} is not importable ({err}); '
            'is the package installed?'
        ) from err


def _parameters(node: str) -> Mapping[str, tuple[Any, str]]:
    _, _, table = _VALIDATORS[node]
    try:
        return getattr(_params_module(node), table)
    except AttributeError as err:
        raise ScenarioError(f'{_VALIDATORS[node][0]} has no {table} table: {err}') from err


def _number(value: Any) -> TypeGuard[float]:
    """An int or a float, not a bool (an int passes as a float, as in the type system)."""
    return isinstance(value, int | float) and not isinstance(value, bool)


def _check_factor(value: Any, where: str = 'realtime_factor') -> None:
    if not _number(value) or not (math.isfinite(value) and value > 0.0):
        raise ScenarioError(f'{where} must be a finite number > 0, got {value!r}')


def _coerce(value: Any, default: Any) -> Any:
    """An int written where the declared default is a double becomes a float (rcl would refuse
    the parameter type otherwise); lists of numbers for list-of-double parameters likewise."""
    if isinstance(default, float) and _number(value):
        return float(value)
    if (
        isinstance(default, list | tuple)
        and isinstance(value, list | tuple)
        and all(_number(x) for x in value)
        and all(isinstance(x, float) for x in default)
    ):
        return [float(x) for x in value]
    return value


def _flatten(params: dict[str, Any], prefix: str = '') -> dict[str, Any]:
    """Nested maps -> dotted names, as rcl reads a params file."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(_flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def _nest(params: dict[str, Any]) -> dict[str, Any]:
    """Dotted names -> nested maps (the canonical ROS 2 params-file form)."""
    out: dict[str, Any] = {}
    for name, value in params.items():
        parts = name.split('.')
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = list(value) if isinstance(value, tuple) else value
    return out


def _write_yaml(path: Path, doc: dict[str, Any]) -> Path:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None), 'utf8')
    except OSError as err:
        raise ScenarioError(f'cannot write {path}: {err.strerror}') from err
    return path
