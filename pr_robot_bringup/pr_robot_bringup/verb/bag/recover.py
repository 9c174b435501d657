"""
``pr-robot bag recover BAG [-o OUT]``: rewrite a bag cut short by a crash as a finished,
indexed one (a file as a file, a bag directory or split bag as a bag directory).
"""

from __future__ import annotations

import argparse

from pr_robot_bag import recover as bag_recover
from pr_robot_bringup.verb.bag import add_bag_argument, fail, load_bag

#: One line for ``pr-robot bag --help``.
HELP = 'rewrite a truncated bag as a finished, indexed one'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the verb's arguments."""
    add_bag_argument(p)
    p.add_argument('-o', '--output', default=None,
                   help='output (default: FILE.recovered.mcap, or DIR.recovered for a bag '
                        'directory); an existing one only with --overwrite, an input never')
    p.add_argument('--overwrite', action='store_true',
                   help='replace an existing output (never the input itself, by inode)')


def main(args: argparse.Namespace) -> int:
    """``bag recover``."""
    bag = load_bag(args.file)
    try:
        res = bag_recover.recover_bag(bag, args.output, overwrite=args.overwrite)
    except ValueError as exc:
        return fail(str(exc))
    state = 'was complete' if res['complete'] else (
        f'was cut short ({res["truncated_bytes"]} trailing bytes dropped)')
    print(f'{bag.path} {state}: {res["messages"]} messages in {res["chunks"]} complete chunks '
          f'kept, {res["bad_chunks"]} corrupt chunks skipped -> {res["output"]}')
    for topic, n in sorted(res['topics'].items()):
        print(f'  {topic}: {n}')
    if res['error']:
        print(f'  note: {res["error"]}')
    return 0
