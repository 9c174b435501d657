"""
``pr-robot run <package> <executable> [args...]``: a node of the suite, like ``ros2 run``.

Example::

    pr-robot run pr_robot_sim pr_sim --ros-args --params-file config/pr_robot.yaml -r __ns:=/r1
"""

from __future__ import annotations

import argparse
import os
from typing import Any

from pr_robot_bringup.graph import NODES, find_executable


def register(subparsers: Any) -> None:
    """Add ``run`` to the ``pr-robot`` parser."""
    run = subparsers.add_parser('run', help='run a node of the suite, like ros2 run',
                                description='pr-robot run <package> <executable> [args...]')
    run.add_argument('package')
    run.add_argument('executable')
    run.add_argument('args', nargs=argparse.REMAINDER,
                     help='passed on unchanged (e.g. --ros-args -p name:=value)')
    run.set_defaults(func=run_node, parser=run)



def run_node(args: argparse.Namespace) -> int:
    """``pr-robot run``: replace this process by the node's console script."""
    path = find_executable(args.package, args.executable)
    if path is None:
        owner = [pkg for pkg, exe in NODES.values() if exe == args.executable]
        hint = f' (it is in {owner[0]})' if owner and owner[0] != args.package else ''
        args.parser.error(f'no executable {args.executable!r} in package {args.package!r}'
                          f'{hint}')
    os.execv(str(path), [str(path), *args.args])
    return 2  # not reached
