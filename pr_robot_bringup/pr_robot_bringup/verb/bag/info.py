"""
``pr-robot bag info FILE [--json]``: duration, topics, types, counts, rates, metadata
(``ros2 bag info``).
"""

from __future__ import annotations

import argparse
import json

from pr_robot_bag import info as bag_info
from pr_robot_bringup.verb.bag import check_file, fail

#: One line for ``pr-robot bag --help``.
HELP = 'summary of a bag (like ros2 bag info)'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the verb's arguments."""
    p.add_argument('file')
    p.add_argument('--json', action='store_true', help='print the summary as JSON')


def main(args: argparse.Namespace) -> int:
    """``bag info``."""
    err = check_file(args.file)
    if err:
        return fail(err)
    info = bag_info.bag_info(args.file)
    if args.json:
        print(json.dumps(info, indent=2, default=str))
    else:
        print(bag_info.format_info(info))
    return 0
