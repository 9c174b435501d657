"""
``pr-robot bag info BAG [--json] [-t] [-v] [--sort name|type|count]``: files, size, storage,
duration, topics, services, counts, rates, metadata (``ros2 bag info``).
"""

from __future__ import annotations

import argparse
import json

from pr_robot_bag import info as bag_info
from pr_robot_bringup.verb.bag import add_bag_argument, load_bag

#: One line for ``pr-robot bag --help``.
HELP = 'summary of a bag (like ros2 bag info)'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the verb's arguments."""
    add_bag_argument(p)
    p.add_argument('--json', action='store_true', help='print the summary as JSON')
    p.add_argument('-t', '--topic-name', action='store_true',
                   help='only the topic names, one a line (as ros2 bag info -t)')
    p.add_argument('-v', '--verbose', action='store_true',
                   help='every custom_data key and each topic\'s size contribution')
    p.add_argument('--sort', default='name', choices=bag_info.SORT_KEYS,
                   help='order of topics and services (default: name)')


def main(args: argparse.Namespace) -> int:
    """``bag info``."""
    bag = load_bag(args.file)
    info = bag_info.bag_info(bag, sizes=args.verbose)
    if args.json:
        print(json.dumps(info, indent=2, default=str))
    elif args.topic_name and not args.verbose:
        for name in bag_info.topic_names(info, args.sort):
            print(name)
    else:
        print(bag_info.format_info(info, sort=args.sort, verbose=args.verbose))
    return 0
