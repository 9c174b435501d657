"""
``pr-robot bag export FILE --csv DIR``: one CSV per decodable topic.
"""

from __future__ import annotations

import argparse

from pr_robot_bag import export as bag_export
from pr_robot_bringup.verb.bag import check_file, fail

#: One line for ``pr-robot bag --help``.
HELP = 'export topics as CSV files'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the verb's arguments."""
    p.add_argument('file')
    p.add_argument('--csv', required=True, metavar='DIR', help='output directory')
    p.add_argument('--topics', nargs='+', default=None)


def main(args: argparse.Namespace) -> int:
    """``bag export --csv DIR``."""
    err = check_file(args.file)
    if err:
        return fail(err)
    res = bag_export.export_csv(args.file, args.csv, args.topics)
    for topic, path in sorted(res['files'].items()):
        print(f'{topic}: {res["rows"][topic]} rows -> {path}')
    for topic, reason in sorted(res['skipped'].items()):
        print(f'{topic}: skipped ({reason})')
    if not res['files']:
        return fail('no decodable topic to export')
    return 0
