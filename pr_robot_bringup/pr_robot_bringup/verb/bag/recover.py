"""
``pr-robot bag recover FILE [-o OUT]``: rewrite a file cut short by a crash as a finished,
indexed file.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pr_robot_bag import recover as bag_recover
from pr_robot_bringup.verb.bag import check_file, fail

#: One line for ``pr-robot bag --help``.
HELP = 'rewrite a truncated bag as a finished, indexed file'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the verb's arguments."""
    p.add_argument('file')
    p.add_argument('-o', '--output', default=None,
                   help='output file (default: FILE with .recovered.mcap)')


def main(args: argparse.Namespace) -> int:
    """``bag recover``."""
    err = check_file(args.file)
    if err:
        return fail(err)
    src = Path(args.file)
    out = Path(args.output) if args.output else src.with_name(src.stem + '.recovered.mcap')
    res = bag_recover.recover(src, out)
    state = 'was complete' if res['complete'] else (
        f'was cut short ({res["truncated_bytes"]} trailing bytes dropped)')
    print(f'{src} {state}: {res["messages"]} messages in {res["chunks"]} complete chunks '
          f'kept, {res["bad_chunks"]} corrupt chunks skipped -> {out}')
    for topic, n in sorted(res['topics'].items()):
        print(f'  {topic}: {n}')
    if res['error']:
        print(f'  note: {res["error"]}')
    return 0
