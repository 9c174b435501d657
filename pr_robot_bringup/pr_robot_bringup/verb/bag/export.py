"""
``pr-robot bag export BAG --csv DIR [--topics T ...]``: one CSV per decodable topic (service
events too: one row per event, request and response flattened).
"""

from __future__ import annotations

import argparse

from pr_robot_bag import export as bag_export
from pr_robot_bag import info as bag_info
from pr_robot_bringup.verb.bag import Progress, add_bag_argument, fail, load_bag

#: One line for ``pr-robot bag --help``.
HELP = 'export topics as CSV files'


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Add the verb's arguments."""
    add_bag_argument(p)
    p.add_argument('--csv', required=True, metavar='DIR', help='output directory')
    p.add_argument('--topics', nargs='+', default=None)
    p.add_argument('--overwrite', action='store_true',
                   help='replace CSV files that exist in DIR (never a file of the bag)')


def main(args: argparse.Namespace) -> int:
    """``bag export --csv DIR``."""
    bag = load_bag(args.file)
    info = bag_info.bag_info(bag)
    names = {t['name'] for t in info['topics']}
    topics = None
    if args.topics is not None:
        topics = [t if t.startswith('/') or t in names else '/' + t for t in args.topics]
        missing = sorted(set(topics) - names)
        if missing:
            return fail(f'no topic {", ".join(missing)} in the bag '
                        f'(it has: {", ".join(sorted(names)) or "none"})')
    progress = Progress('exporting')
    res = bag_export.export_csv(bag, args.csv, topics, progress=progress,
                                overwrite=args.overwrite)
    progress.finish()
    kinds = {t['name']: 'service events' if t.get('service_event') else 'rows'
             for t in info['topics']}
    for topic, path in sorted(res['files'].items()):
        print(f'{topic}: {res["rows"][topic]} {kinds.get(topic, "rows")} -> {path}')
    for topic, reason in sorted(res['skipped'].items()):
        print(f'{topic}: skipped ({reason})')
    empty = sorted(n for n in (topics or names) if n not in res['files']
                   and n not in res['skipped'])
    if empty:
        print(f'no messages on: {", ".join(empty)}')
    if not res['files']:
        return fail('no decodable messages to export')
    return 0
