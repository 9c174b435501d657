"""
``pr-robot bag``: inspect, replay, plot, export and recover recorded MCAP runs; one module a
sub-verb (``info``, ``play``, ``plot``, ``export``, ``recover``), each with ``HELP``,
``add_arguments(parser)`` and ``main(args) -> int``, as ``ros2bag``'s verbs.

Exit codes: 0 success, 1 failure (unreadable file, nothing to plot, ...), 2 bad usage.
"""

from __future__ import annotations

import importlib
import os
import sys
from typing import Any

from pr_robot_bag.reader import MCAP_MAGIC

#: The sub-verbs, in ``--help`` order.
VERBS = ('info', 'play', 'plot', 'export', 'recover')


def register(subparsers: Any) -> None:
    """Add ``bag`` and its sub-verbs to the ``pr-robot`` subparsers."""
    bag = subparsers.add_parser('bag', help='inspect, replay, plot, export, recover MCAP runs',
                                description=__doc__.split('\n\n')[0].strip())
    sub = bag.add_subparsers(dest='bag_command', metavar='SUBCOMMAND')
    sub.required = True
    for name in VERBS:
        verb = importlib.import_module(f'{__name__}.{name}')
        p = sub.add_parser(name, help=verb.HELP)
        verb.add_arguments(p)
        p.set_defaults(func=verb.main)


def fail(msg: str) -> int:
    """Print ``pr-robot bag: error: msg`` on stderr; return exit code 1."""
    print(f'pr-robot bag: error: {msg}', file=sys.stderr)
    return 1


def check_file(path: str) -> str | None:
    """Return why ``path`` is not a readable MCAP file, or None."""
    if not os.path.isfile(path):
        return f'no such file: {path}'
    with open(path, 'rb') as f:
        if f.read(8) != MCAP_MAGIC:
            return f'not an MCAP file: {path}'
    return None
