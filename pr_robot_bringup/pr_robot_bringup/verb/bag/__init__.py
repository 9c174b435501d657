"""
``pr-robot bag``: inspect, replay, plot, export and recover recorded runs; one module a
sub-verb (``info``, ``play``, ``plot``, ``export``, ``recover``), each with ``HELP``,
``add_arguments(parser)`` and ``main(args) -> int``, as ``ros2bag``'s verbs.

Every verb takes a bag as ``ros2 bag`` does: a bag directory, its ``metadata.yaml``, one file
(``.mcap``, ``.mcap.zstd``), or all the files of a split bag in order
(:func:`pr_robot_bag.bag.open_bag`).

Exit codes: 0 success, 1 failure (unreadable bag, nothing to plot, ...), 2 bad usage. Bad input
gives one ``pr-robot bag: error: ...`` line, never a traceback; a closed stdout (``| head``)
ends the verb quietly.
"""

from __future__ import annotations

import argparse
import functools
import importlib
import os
import sys
import time
from typing import Any, Callable

from pr_robot_bag.bag import Bag, BagError, open_bag
from pr_robot_bag.outputs import OutputError

from pr_robot_bringup.inputs import NEGATIVE_NUMBER, check_args, ranged_options

#: The options whose ranges pr_robot_bringup.inputs checks (issue 16.5; those a verb has).
BAG_RANGED = ('rate', 'start_offset', 'delay', 'wait_for_subscribers', 'clock', 'max_loops')
#: The sub-verbs, in ``--help`` order.
VERBS = ('info', 'play', 'plot', 'export', 'recover')


def register(subparsers: Any) -> None:
    """Add ``bag`` and its sub-verbs to the ``pr-robot`` subparsers."""
    bag = subparsers.add_parser('bag', help='inspect, replay, plot, export, recover bags',
                                description=__doc__.split('\n\n')[0].strip())
    sub = bag.add_subparsers(dest='bag_command', metavar='SUBCOMMAND')
    sub.required = True
    for name in VERBS:
        verb = importlib.import_module(f'{__name__}.{name}')
        p = sub.add_parser(name, help=verb.HELP, description=verb.__doc__.strip())
        p._negative_number_matcher = NEGATIVE_NUMBER  # noqa: SLF001 (argparse has no API)
        verb.add_arguments(p)
        ranged_options(p, *BAG_RANGED)
        p.set_defaults(func=guarded(verb.main), parser=p)


def add_bag_argument(p: argparse.ArgumentParser) -> None:
    """The positional bag of every verb (``args.file``: a list of paths)."""
    p.add_argument('file', nargs='+', metavar='BAG',
                   help='bag directory, its metadata.yaml, a .mcap / .mcap.zstd file, or the '
                        'files of one split bag in order')


def fail(msg: str) -> int:
    """Print ``pr-robot bag: error: msg`` on stderr; return exit code 1."""
    print(f'pr-robot bag: error: {msg}', file=sys.stderr)
    return 1


def usage(msg: str) -> int:
    """Print a usage error line; return exit code 2."""
    print(f'pr-robot bag: error: {msg}', file=sys.stderr)
    return 2


def load_bag(paths: list[str]) -> Bag:
    """:func:`open_bag` of the verb's positional arguments (raises :class:`BagError`)."""
    return open_bag(paths)


def guarded(main: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Wrap a verb: BagError / OSError -> one error line, exit 1; a closed stdout -> exit 0."""

    @functools.wraps(main)
    def run(args: argparse.Namespace) -> int:
        if getattr(args, 'parser', None) is not None:
            check_args(args.parser, args)   # ranges: one line, exit 2
        try:
            code = main(args)
            sys.stdout.flush()
            return code
        except BrokenPipeError:
            # the reader went away (`| head`): say nothing more, as cat does
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return 0
        except (BagError, OutputError) as exc:
            return fail(str(exc))
        except FileExistsError as exc:
            return fail(str(exc))
        except OSError as exc:
            return fail(f'{exc.filename or ""}: {exc.strerror or exc}'.lstrip(': '))
        except KeyboardInterrupt:
            return 130

    return run


def check_file(path: str) -> str | None:
    """Return why ``path`` is not a readable bag, or None (kept for callers of the old API)."""
    try:
        open_bag(path)
    except BagError as exc:
        return str(exc)
    return None


def number(kind: type = float, minimum: float | None = None, allow_inf: bool = False
           ) -> Callable[[str], Any]:
    """argparse type: a number in any notation Python reads, checked against ``minimum``."""

    def parse(text: str) -> Any:
        try:
            value = kind(text) if kind is not int else int(text, 0)
        except ValueError:
            raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
        if kind is float and value != value:
            raise argparse.ArgumentTypeError('not a number: nan')
        if not allow_inf and kind is float and abs(value) == float('inf'):
            raise argparse.ArgumentTypeError(f'must be finite: {text!r}')
        if minimum is not None and value < minimum:
            raise argparse.ArgumentTypeError(f'must be >= {minimum:g}: {text!r}')
        return value

    parse.__name__ = kind.__name__
    return parse


class Progress:
    """
    Progress on stderr for long work: nothing for the first ``after_s`` seconds, then a line
    at most every ``every_s`` (``\\r``-rewritten on a terminal). ``PR_ROBOT_BAG_PROGRESS_S``
    overrides ``after_s`` (0: from the start).
    """

    def __init__(self, label: str, after_s: float = 1.0, every_s: float = 1.0) -> None:
        self.label = label
        env = os.environ.get('PR_ROBOT_BAG_PROGRESS_S')
        self.after_s = float(env) if env else after_s
        self.every_s = min(every_s, self.after_s) if self.after_s > 0 else 0.0
        self.t0 = time.monotonic()
        self.last = -float('inf')
        self.shown = False
        self.tty = sys.stderr.isatty()

    def __call__(self, done: float, total: float, unit: str = 'MiB', scale: float = 2 ** -20
                 ) -> None:
        now = time.monotonic()
        if now - self.t0 < self.after_s or now - self.last < self.every_s or total <= 0:
            return
        self.last = now
        self.shown = True
        self._final = (total, unit, scale)
        self._show(done, total, unit, scale)

    def _show(self, done: float, total: float, unit: str, scale: float) -> None:
        text = (f'{self.label}: {min(100.0, 100.0 * done / total):3.0f}% '
                f'({done * scale:.1f} of {total * scale:.1f} {unit})')
        print(('\r' + text) if self.tty else text, end='' if self.tty else '\n',
              file=sys.stderr, flush=True)

    def finish(self) -> None:
        """Once progress was shown: the 100 % line (and the end of a ``\\r`` line)."""
        if self.shown:
            total, unit, scale = self._final
            self._show(total, total, unit, scale)
            if self.tty:
                print(file=sys.stderr, flush=True)
