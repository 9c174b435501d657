"""
The ``pr-robot`` umbrella command: one argparse parser, one verb per module of
:mod:`pr_robot_bringup.verb`.

Each verb module exposes ``register(subparsers) -> None``, which adds its parser and sets
``func`` (via ``set_defaults(func=...)``) to a callable ``func(args) -> int`` returning the exit
code. The verbs are a fixed list, :data:`VERBS`; an import error is a bug and propagates.

Exit codes: 0 success, 1 the requested operation failed (e.g. a move not reachable within the
planner's bounds), 2 bad usage (argparse's own convention).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import importlib
import sys
from typing import Optional

#: The verb modules (``pr_robot_bringup.verb.<name>``), in the order ``--help`` lists them.
VERBS = ('simulate', 'bag', 'run', 'launch', 'plan', 'sweep')


def build_parser() -> argparse.ArgumentParser:
    """Return the ``pr-robot`` parser with every verb registered."""
    parser = argparse.ArgumentParser(
        prog='pr-robot',
        description='Two-stage control of the planar PR underactuated robot '
                    '(Li, Wei, Huang, Actuators 2024): offline simulation and tools.')
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    subparsers.required = True
    for name in VERBS:
        importlib.import_module(f'{__package__}.verb.{name}').register(subparsers)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Parse ``argv`` (default ``sys.argv[1:]``), run the subcommand and return its exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == '__main__':
    sys.exit(main())
