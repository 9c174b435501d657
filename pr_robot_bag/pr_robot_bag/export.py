"""
``bag export``: decoded messages flattened to one CSV file per topic; no ROS import.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
import re
from typing import Any, Callable, Iterable

from pr_robot_bag.info import ns_to_s_text
from pr_robot_bag.outputs import atomic_file, check_output
from pr_robot_bag.reader import decode_messages

# ----------------------------------------------------------------------------------------------
# CSV export
# ----------------------------------------------------------------------------------------------

_SCALARS = (bool, int, float, str, bytes)


def flatten_message(msg: Any, prefix: str = '') -> dict[str, Any]:
    """
    Flatten a decoded message to ``{'field.sub[i]': scalar}`` columns.

    Sequences are expanded element by element (``position[0]``, ``position[1]``); ``bytes``
    become hex; floats keep their repr (NaN stays ``nan``).
    """
    out: dict[str, Any] = {}
    if isinstance(msg, _SCALARS) or msg is None:
        out[prefix or 'value'] = msg.hex() if isinstance(msg, bytes) else msg
        return out
    if isinstance(msg, (list, tuple)) or (hasattr(msg, '__len__') and hasattr(msg, 'dtype')):
        for i, v in enumerate(msg):
            out.update(flatten_message(v, f'{prefix}[{i}]'))
        return out
    slots = getattr(type(msg), '__slots__', None) or list(vars(msg))
    for name in slots:
        if name.startswith('_'):
            continue
        key = f'{prefix}.{name}' if prefix else name
        out.update(flatten_message(getattr(msg, name), key))
    return out


def _csv_name(topic: str) -> str:
    name = topic.strip('/').replace('/', '__') or 'root'
    return re.sub(r'[^A-Za-z0-9_.-]', '_', name) + '.csv'


def export_csv(path: Any, out_dir: str | os.PathLike,
               topics: Iterable[str] | None = None,
               progress: Callable[[int, int], None] | None = None,
               overwrite: bool = False) -> dict[str, Any]:
    """
    Write one CSV per decodable topic of a bag into ``out_dir``; report the others.

    Before anything is read, every CSV the bag's topics would give is checked: one that exists
    is refused unless ``overwrite``, one that is a file of the bag (by inode) always
    (:func:`pr_robot_bag.outputs.check_output`); each file appears only once complete.

    Columns: ``log_time_ns, publish_time_ns, log_time_s`` then the flattened fields
    (:func:`flatten_message`) in first-seen order. Returns ``{'files': {topic: path},
    'rows': {topic: n}, 'skipped': {topic: reason}}``.
    """
    from pr_robot_bag.bag import as_bag
    from pr_robot_bag.reader import schemas_by_topic

    bag = as_bag(path)
    out_dir = Path(out_dir)
    inputs = [*bag.files] + ([bag.directory] if bag.directory is not None else [])
    wanted = set(topics) if topics is not None else set(schemas_by_topic(bag))
    for topic in sorted(wanted):
        check_output(out_dir / _csv_name(topic), inputs, overwrite)
    out_dir.mkdir(parents=True, exist_ok=True)
    unknown: dict[str, str] = {}
    rows: dict[str, list[dict[str, Any]]] = {}
    columns: dict[str, dict[str, None]] = {}
    for m in decode_messages(bag, topics, unknown, progress=progress):
        row = {'log_time_ns': m.log_time_ns, 'publish_time_ns': m.publish_time_ns,
               'log_time_s': ns_to_s_text(m.log_time_ns)}
        row.update(flatten_message(m.msg))
        rows.setdefault(m.topic, []).append(row)
        cols = columns.setdefault(m.topic, {})
        for k in row:
            cols.setdefault(k, None)
    files = {}
    for topic, topic_rows in rows.items():
        fn = out_dir / _csv_name(topic)
        with atomic_file(check_output(fn, inputs, overwrite), overwrite) as tmp, \
                open(tmp, 'w', newline='', encoding='utf-8') as stream:
            wr = csv.DictWriter(stream, fieldnames=list(columns[topic]), restval='')
            wr.writeheader()
            for row in topic_rows:
                wr.writerow({k: (repr(v) if isinstance(v, float) and not math.isfinite(v)
                                 else v) for k, v in row.items()})
        files[topic] = str(fn)
    return {'files': files, 'rows': {t: len(r) for t, r in rows.items()}, 'skipped': unknown}
