"""
``bag info``: what a file holds (topics, counts, rates, times, metadata) and its text form;
no ROS import.
"""

from __future__ import annotations

import io
import os
from pathlib import Path
import struct
import time
from typing import Any, BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
)

from pr_robot_bag.metadata import parse_metadata_records
from pr_robot_bag.reader import ScanResult, open_indexed, scan_records

# ----------------------------------------------------------------------------------------------
# bag info
# ----------------------------------------------------------------------------------------------


def _channel_time_span(f: BinaryIO, summary: Any, channel_id: int) -> tuple[int, int] | None:
    """First and last log time of a channel from the message indexes of its outer chunks."""
    idx = [c for c in summary.chunk_indexes if channel_id in c.message_index_offsets]
    if not idx:
        return None
    idx.sort(key=lambda c: c.chunk_start_offset)
    times: list[int] = []
    for c in {id(x): x for x in (idx[0], idx[-1])}.values():
        # the first/last chunk by offset need not hold the extreme times if the data is out
        # of order; widen with the chunk's own bounds below
        f.seek(c.message_index_offsets[channel_id])
        head = f.read(9)
        opcode, length = struct.unpack('<BQ', head)
        if opcode != Opcode.MESSAGE_INDEX:
            return None
        mi = MessageIndex.read(ReadDataStream(io.BytesIO(f.read(length))))
        times.extend(t for t, _ in mi.records)
    if not times:
        return None
    return min(times), max(times)


def bag_info(path: str | os.PathLike) -> dict[str, Any]:
    """
    Return what ``ros2 bag info`` shows, as a dict.

    Keys: ``path``, ``size_bytes``, ``profile``, ``library``, ``indexed`` (False: the file has no
    summary and was scanned, e.g. after a crash), ``start_ns``, ``end_ns``, ``duration_s``,
    ``message_count``, ``chunk_count``, ``compression``, ``topics`` (list of ``{name, type,
    count, rate_hz, schema_encoding, type_hash, decodable}``; ``decodable`` is False for
    topics whose schema is not ``ros2msg`` or ``ros2idl``), ``unknown_types`` and
    ``metadata`` (``{record name: map}``; ``rosbag2`` is the parsed ``serialized_metadata``).
    Only the summary is read for an indexed file (plus two message indexes per topic for
    ``rate_hz`` = (count - 1) / (last - first log time)).
    """
    path = Path(path)
    out: dict[str, Any] = {'path': str(path), 'size_bytes': path.stat().st_size}
    with open(path, 'rb') as f:
        reader, summary = open_indexed(f)
        if summary is not None and summary.statistics is not None:
            header = reader.get_header()
            st = summary.statistics
            out.update(profile=header.profile, library=header.library, indexed=True,
                       start_ns=st.message_start_time, end_ns=st.message_end_time,
                       message_count=st.message_count, chunk_count=st.chunk_count)
            out['compression'] = sorted({c.compression for c in summary.chunk_indexes})
            topics = []
            for cid, ch in sorted(summary.channels.items()):
                sch = summary.schemas.get(ch.schema_id)
                count = st.channel_message_counts.get(cid, 0)
                span = _channel_time_span(f, summary, cid) if count > 1 else None
                topics.append(_topic_entry(ch, sch, count, span))
            meta = parse_metadata_records(reader.iter_metadata())
        else:
            res = ScanResult()
            schemas: dict[int, Schema] = {}
            channels: dict[int, Channel] = {}
            counts: dict[int, int] = {}
            first: dict[int, int] = {}
            last: dict[int, int] = {}
            metas: list[Metadata] = []
            header = None
            f.seek(0)
            for rec in scan_records(f, res):
                if isinstance(rec, Header):
                    header = rec
                elif isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Metadata):
                    metas.append(rec)
                elif isinstance(rec, Message):
                    c = rec.channel_id
                    counts[c] = counts.get(c, 0) + 1
                    first[c] = min(first.get(c, rec.log_time), rec.log_time)
                    last[c] = max(last.get(c, rec.log_time), rec.log_time)
            out.update(profile=header.profile if header else '',
                       library=header.library if header else '', indexed=False,
                       start_ns=min(first.values()) if first else 0,
                       end_ns=max(last.values()) if last else 0,
                       message_count=sum(counts.values()), chunk_count=res.chunks,
                       compression=[], complete=res.complete,
                       truncated_bytes=res.truncated_bytes, scan_error=res.error)
            topics = [_topic_entry(ch, schemas.get(ch.schema_id), counts.get(cid, 0),
                                   (first[cid], last[cid]) if cid in first else None)
                      for cid, ch in sorted(channels.items())]
            meta = parse_metadata_records(metas)
    count = out['message_count']
    out['duration_s'] = (out['end_ns'] - out['start_ns']) * 1e-9 if count else 0.0
    out['topics'] = topics
    out['unknown_types'] = sorted({t['type'] or '(no schema)' for t in topics
                                   if not t['decodable']})
    out['metadata'] = meta
    return out


def _topic_entry(ch: Channel, sch: Schema | None, count: int,
                 span: tuple[int, int] | None) -> dict[str, Any]:
    rate = 0.0
    if span is not None and count > 1 and span[1] > span[0]:
        rate = (count - 1) / ((span[1] - span[0]) * 1e-9)
    enc = sch.encoding if sch is not None else ''
    return {
        'name': ch.topic,
        'type': sch.name if sch is not None else '',
        'count': int(count),
        'rate_hz': rate,
        'message_encoding': ch.message_encoding,
        'schema_encoding': enc,
        'type_hash': ch.metadata.get('topic_type_hash', ''),
        'decodable': ch.message_encoding == 'cdr' and enc in ('ros2msg', 'ros2idl')
        and bool(sch is not None and sch.data),
    }


def ns_to_s_text(ns: int) -> str:
    """Integer nanoseconds as exact decimal seconds text (``'12.000000345'``)."""
    sign = '-' if ns < 0 else ''
    ns = abs(int(ns))
    return f'{sign}{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}'


def format_info(info: dict[str, Any]) -> str:
    """Render :func:`bag_info` as ``ros2 bag info`` style text."""
    start = info['start_ns'] * 1e-9
    lines = [
        f'Files:             {info["path"]}',
        f'Bag size:          {_human_size(info["size_bytes"])}',
        'Storage id:        mcap',
        f'Profile:           {info.get("profile", "")}'
        + ('' if info.get('indexed', True) else '   (NOT FINISHED: scanned, run `bag recover`)'),
        f'Duration:          {info["duration_s"]:.9f}s',
        f'Start:             {_stamp(start)} ({ns_to_s_text(info["start_ns"])})',
        f'End:               {_stamp(info["end_ns"] * 1e-9)} ({ns_to_s_text(info["end_ns"])})',
        f'Messages:          {info["message_count"]}',
        f'Chunks:            {info.get("chunk_count", 0)} '
        f'({", ".join(c or "none" for c in info.get("compression", [])) or "-"})',
    ]
    rb = info['metadata'].get('rosbag2', {})
    if rb.get('ros_distro'):
        lines.append(f'ROS distro:        {rb["ros_distro"]}')
    width = max((len(t['name']) for t in info['topics']), default=0)
    for i, t in enumerate(info['topics']):
        label = 'Topic information: ' if i == 0 else ' ' * 19
        extra = '' if t['decodable'] else ' | UNKNOWN TYPE (no ros2msg schema)'
        lines.append(f'{label}Topic: {t["name"]:<{width}} | Type: {t["type"] or "?"} | '
                     f'Count: {t["count"]} | Rate: {t["rate_hz"]:.1f} Hz | '
                     f'Serialization Format: {t["message_encoding"]}{extra}')
    custom = rb.get('custom_data') or {}
    if custom:
        lines.append('Custom data:')
        for k in sorted(custom):
            lines.append(f'  {k}: {custom[k]}')
    others = [k for k in info['metadata'] if k != 'rosbag2']
    for k in others:
        lines.append(f'Metadata record {k!r}: {len(info["metadata"][k])} keys')
    return '\n'.join(lines)


def _human_size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024
    return f'{n} B'


def _stamp(t_s: float) -> str:
    if t_s < 1e8:  # sim time: seconds since the sim started, not a date
        return f'{t_s:.3f} s (sim time)'
    return time.strftime('%b %d %Y %H:%M:%S UTC', time.gmtime(t_s))


