"""
The ``pr-robot`` umbrella command: one argparse parser, one verb per module of
:mod:`pr_robot_bringup.verb`.

Each verb module exposes ``register(subparsers) -> None``, which adds its parser and sets
``func`` (via ``set_defaults(func=...)``) to a callable ``func(args) -> int`` returning the exit
code. The verbs are a fixed list, :data:`VERBS`; an import error is a bug and propagates.

Exit codes: 0 success, 1 the requested operation failed (e.g. a move that did not arrive), 2 bad
usage (argparse's own convention), 130 interrupted (Ctrl-C), 143 terminated (SIGTERM, launch),
141 stdout closed by its reader (``| head``; quietly, as the shell's own tools).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import importlib
import os
import sys
from typing import Optional

from pr_robot_bringup.inputs import NEGATIVE_NUMBER, UsageError

#: The verb modules (``pr_robot_bringup.verb.<name>``), in the order ``--help`` lists them.
VERBS = ('simulate', 'bag', 'run', 'launch', 'plan', 'move', 'sweep')


class OneLineErrorParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line (``prog: error: ...``), exit 2.

    Every sub-parser (``pr-robot launch``, ``pr-robot bag info``, ...) is of this class too.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        # -1e3, -inf, -.5 are values wherever a number is expected, not unknown options
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str):
        self.exit(2, f'{self.prog}: error: {message} (see {self.prog} --help)\n')


def build_parser() -> argparse.ArgumentParser:
    """Return the ``pr-robot`` parser with every verb registered."""
    parser = OneLineErrorParser(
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
    try:
        return int(args.func(args))
    except UsageError as exc:   # a verb's bad input found after parsing: one line, exit 2
        print(f'pr-robot {args.command}: error: {exc}', file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f'pr-robot {args.command}: interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader of stdout went away (`pr-robot bag info | head`): stop quietly, as the
        # shell's own tools do; stdout goes to /dev/null so the interpreter's flush at exit
        # does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141


if __name__ == '__main__':
    sys.exit(main())
