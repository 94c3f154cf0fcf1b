"""The `needle` command.

    needle run [SCENARIO] [options] the node graph of a scenario, each node a process, recorded
    needle analyze BAG              metrics table and plots of a recorded run
    needle replay BAG               re-publish a bag with /clock (e.g. for another tracker)
    needle view BAG                 serve a bag to Foxglove (WebSocket, play / pause / seek)
    needle scenarios                list the scenarios
    needle study NAME [options]     batch reproductions of the papers (in-process)
    needle studies                  list the studies
    needle realism [--markdown]     the lab preset's parameters, values and sources
    needle plugins                  the installed plug-ins (laws, paths, tissues, sensors)
    needle sweep SPEC.yaml          a grid / random sample of parameters, N trials per point

The studies and the node graph call the same ROS-free cores.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from types import ModuleType

from rich.console import Console

from needle_bringup.errors import NeedleBringupError
from needle_bringup.studies import STUDIES

__all__ = ['build_parser', 'main']

_EPILOG = """examples:
  needle run                                the default scenario (Fallahi case 1) as a node graph
  needle run rucker_phantom --seed 3        Rucker Table I target 1, seed 3
  needle run fallahi_case2 --rate realtime  paced by the wall clock (the plant never waits)
  needle analyze bags/fallahi_case1_<stamp> metrics and plots of a recorded run
  needle run --foxglove                     ... and watch it live in Foxglove (ws://127.0.0.1:8765)
  needle view bags/fallahi_case1_<stamp>    a recorded run in Foxglove (play, pause, seek)
  needle scenarios                          the scenarios and what they reproduce
  needle study fallahi-table2               Fallahi Table 2 (3 cases x 9 trials)
  needle study fallahi-table2 --trials 3    quicker, 3 trials per case
  needle study rucker-bound --json out.json Rucker Fig. 2 (1000 cases) with JSON
  needle study rucker-targets               Rucker Tables I-III
  needle study fallahi-table2 --scheduler tcp://10.0.0.5:8786   the trials on a Dask cluster
  needle plugins                            installed plug-in laws, paths and tissues
  needle sweep examples/sweep_laws.yaml     a parameter sweep: Parquet/CSV table and plots
Units: everything is SI inside; tables and plots show mm for people."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='needle',
        description='needle-steering: bevel-tip needle steering simulation (Fallahi et al.; '
        'Rucker et al., T-RO 2013).',
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    verbs = parser.add_subparsers(dest='verb', metavar='VERB')
    verbs.required = True
    study = verbs.add_parser(
        'study',
        help='run a paper reproduction study',
        description='Batch reproductions of the papers, in-process, with progress bars, '
        'a table with the paper numbers beside ours, PNG plots and optional JSON.',
    )
    names = study.add_subparsers(dest='study', metavar='NAME')
    names.required = True
    for name, module in STUDIES.items():
        _add_module_verb(names, name, module, module.HELP, module.__doc__ or module.HELP)
    verbs.add_parser('studies', help='list the studies')
    real = verbs.add_parser(
        'realism',
        help='the lab preset: every parameter, its value and its source',
        description="The parameters of `--realism lab` per set-up (Fallahi's 18 G needle in "
        "plastisol with ultrasound, Rucker's Nitinol tube with an EM coil): value, unit, kind "
        '(literature, derived, assumed, calibrated) and source. docs/realism.md holds the same '
        'table (--markdown prints it).',
    )
    real.add_argument('--setup', choices=('fallahi', 'rucker'), help='only this set-up')
    real.add_argument('--markdown', action='store_true', help='print the markdown table')
    _add_graph_verbs(verbs)
    return parser


def _add_module_verb(
    verbs, name: str, module: ModuleType, help_text: str, description: str | None
) -> None:
    """Add the verb `name` whose options come from ``module.add_arguments(parser)`` and whose
    action is ``module.run(args, console)`` (every verb module and every study has both)."""
    sub = verbs.add_parser(
        name,
        help=help_text,
        description=(description or '').strip(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    module.add_arguments(sub)
    sub.set_defaults(func=module.run)


#: verb -> (module of needle_bringup, --help line); the module's docstring is the description
_GRAPH_VERBS = {
    'run': ('run', 'run a scenario as a node graph (one process per node), recorded to a bag'),
    'analyze': ('analysis', 'metrics table and plots of a recorded run'),
    'replay': ('replay', 're-publish a recorded run with /clock (ros2 bag play)'),
    'view': (
        'foxglove.view',
        'serve a recorded run to Foxglove over WebSocket (play, pause, seek)',
    ),
    'sweep': (
        'sweep',
        'a grid or random sample of parameters, N trials per point, on any executor',
    ),
    'plugins': ('plugins', 'list the installed plug-ins (entry points) and whether each loads'),
}


def _add_graph_verbs(verbs) -> None:
    # imported when the parser is built, not when this module is imported
    for name, (module_name, help_text) in _GRAPH_VERBS.items():
        module = importlib.import_module(f'needle_bringup.{module_name}')
        _add_module_verb(verbs, name, module, help_text, module.__doc__)
    verbs.add_parser(
        'scenarios',
        help='list the scenarios of `needle run`',
        description='The scenario files shipped in needle_bringup/scenarios, with descriptions.',
    )


def _print_scenarios(console: Console) -> None:
    from rich.table import Table

    from needle_bringup.scenario import DEFAULT_SCENARIO, scenario_descriptions

    table = Table(title='needle run SCENARIO')
    table.add_column('scenario')
    table.add_column('description')
    for name, description in scenario_descriptions():
        label = f'{name} (default)' if name == DEFAULT_SCENARIO else name
        table.add_row(label, description)
    console.print(table)


def _print_realism(console: Console, setup: str | None, markdown: bool) -> None:
    from rich.table import Table

    from needle_bringup.realism import LAB, markdown_table

    if markdown:
        sys.stdout.write(markdown_table())
        return
    table = Table(title='needle --realism lab: parameters (docs/realism.md)')
    for col in ('set-up', 'node', 'parameter', 'value', 'unit', 'kind', 'source'):
        table.add_column(col, overflow='fold')
    for e in LAB:
        if setup is None or e.setup == setup:
            value = e.value if isinstance(e.value, str | list) else f'{e.value:.4g}'
            table.add_row(e.setup, e.node, e.name, str(value), e.unit, e.kind, e.source)
    console.print(table)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # Markup off: table cells like '[mm]' or '[s]' are units, not rich style tags.
    console = Console(markup=False, highlight=False)
    if args.verb == 'studies':
        for name, module in STUDIES.items():
            console.print(f'{name:22s} {module.HELP}')
        return 0
    if args.verb == 'scenarios':
        _print_scenarios(console)
        return 0
    if args.verb == 'realism':
        _print_realism(console, args.setup, args.markdown)
        return 0
    try:
        result = args.func(args, console)
    except NeedleBringupError as err:
        console.print(f'error: {err}', style='red')
        return 2
    except ValueError as err:
        # Core validation errors (bad parameters) carry a message naming the value.
        console.print(f'error: {err}', style='red')
        return 2
    except KeyboardInterrupt:
        console.print('interrupted', style='yellow')
        return 130
    # Graph verbs return their exit status; studies return their result dict.
    return result if isinstance(result, int) and not isinstance(result, bool) else 0


if __name__ == '__main__':
    sys.exit(main())
