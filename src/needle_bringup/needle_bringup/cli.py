"""The `needle` command.

    needle study NAME [options]     batch reproductions of the papers (in-process)
    needle studies                  list the studies

The node-graph verbs (`run`, `analyze`, `replay`, `scenarios`) arrive with the
ROS nodes; the studies call the same cores the nodes will.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from rich.console import Console

from needle_bringup.errors import NeedleBringupError
from needle_bringup.studies import STUDIES

__all__ = ['build_parser', 'main']

_EPILOG = """examples:
  needle study fallahi-table2               Fallahi Table 2 (3 cases x 9 trials)
  needle study fallahi-table2 --trials 3    quicker, 3 trials per case
  needle study rucker-bound --json out.json Rucker Fig. 2 (1000 cases) with JSON
  needle study rucker-targets               Rucker Tables I-III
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
        sub = names.add_parser(
            name, help=module.HELP, description=(module.__doc__ or module.HELP).strip()
        )
        sub.formatter_class = argparse.RawDescriptionHelpFormatter
        module.add_arguments(sub)
        sub.set_defaults(func=module.run)
    verbs.add_parser('studies', help='list the studies')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # Markup off: table cells like '[mm]' or '[s]' are units, not rich style tags.
    console = Console(markup=False, highlight=False)
    if args.verb == 'studies':
        for name, module in STUDIES.items():
            console.print(f'{name:22s} {module.HELP}')
        return 0
    try:
        args.func(args, console)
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
    return 0


if __name__ == '__main__':
    sys.exit(main())
