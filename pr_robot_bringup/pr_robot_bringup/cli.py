"""
The ``pr-robot`` umbrella command: one argparse parser, one subcommand per module.

Each subcommand lives in its own module of this package and exposes
``register(subparsers) -> None``, which adds its parser and sets ``func`` (via
``set_defaults(func=...)``) to a callable ``func(args) -> int`` returning the exit code.
The modules are a fixed list, :data:`SUBCOMMAND_MODULES`; one that does not exist yet is
simply not registered (any other import error is a bug and propagates).

Exit codes: 0 success, 1 the requested operation failed (e.g. a move not reachable within the
planner's bounds), 2 bad usage (argparse's own convention).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import importlib
import sys
from typing import Optional

#: The subcommand modules of ``pr_robot_control``, in the order ``--help`` lists them.
SUBCOMMAND_MODULES = ('simulate_cmd', 'bag_cmd', 'launch_cmd', 'sweep_cmd')


def build_parser() -> argparse.ArgumentParser:
    """Return the ``pr-robot`` parser with every subcommand module that exists registered."""
    parser = argparse.ArgumentParser(
        prog='pr-robot',
        description='Two-stage control of the planar PR underactuated robot '
                    '(Li, Wei, Huang, Actuators 2024): offline simulation and tools.')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    subparsers.required = True
    for name in SUBCOMMAND_MODULES:
        module_name = f'{__package__}.{name}'
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name == module_name:
                continue  # that subcommand has not been written yet
            raise
        module.register(subparsers)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the subcommand and return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == '__main__':
    sys.exit(main())
