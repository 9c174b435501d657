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

from pr_robot_bag import loss as bag_loss
from pr_robot_bag.bag import as_bag
from pr_robot_bag.definitions import is_service_event, service_name, service_type
from pr_robot_bag.metadata import parse_metadata_records, parse_qos_profiles
from pr_robot_bag.reader import (
    CorruptBag,
    ScanResult,
    damaged_as_error,
    open_indexed,
    read_messages,
    scan_records,
    verify_chunks,
)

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
        if len(head) < 9:
            raise CorruptBag(f'message index offset {c.message_index_offsets[channel_id]} '
                             'past the end of the file')
        opcode, length = struct.unpack('<BQ', head)
        if opcode != Opcode.MESSAGE_INDEX:
            raise CorruptBag(f'no message index at {c.message_index_offsets[channel_id]}')
        body = f.read(length) if length <= os.fstat(f.fileno()).st_size else b''
        if len(body) < length:
            raise CorruptBag(f'message index at {c.message_index_offsets[channel_id]} '
                             'overruns the file')
        try:
            mi = MessageIndex.read(ReadDataStream(io.BytesIO(body)))
        except Exception as exc:
            raise CorruptBag(f'damaged message index at '
                             f'{c.message_index_offsets[channel_id]}: {exc}') from None
        times.extend(t for t, _ in mi.records)
    if not times:
        return None
    return min(times), max(times)


def bag_info(bag: Any, sizes: bool = False) -> dict[str, Any]:
    """
    Return what ``ros2 bag info`` shows, as a dict, for a bag (:func:`open_bag`'s input).

    Keys: ``path`` (as given), ``files`` (storage files in order), ``bag_directory`` (or None),
    ``storage_identifier`` (``mcap``/``sqlite3``), ``compression_format``/``compression_mode``
    (file compression), ``version`` (rosbag2 metadata version, 0 if none), ``ros_distro``,
    ``services`` (``[{name, type, topic, count}]``, the service-event channels),
    ``size_bytes``, ``profile``, ``library``, ``indexed`` (False: the file has no
    summary and was scanned, e.g. after a crash), ``start_ns``, ``end_ns``, ``duration_s``,
    ``message_count``, ``chunk_count``, ``compression``, ``topics`` (list of ``{name, type,
    count, rate_hz, schema_encoding, type_hash, decodable}``; ``decodable`` is False for
    topics whose schema is not ``ros2msg`` or ``ros2idl``), ``unknown_types`` and
    ``metadata`` (``{record name: map}``; ``rosbag2`` is the parsed ``serialized_metadata``, or
    the bag's metadata.yaml when it has one). Each topic also has ``service_event`` (True for a
    service's event channel). Only the summary is read for an indexed file (plus two message
    indexes per topic for ``rate_hz`` = (count - 1) / (last - first log time)); with ``sizes``
    every message is read for each topic's ``size_bytes`` (``--verbose``). ``loss`` is what
    the recorder counted as missing (:func:`pr_robot_bag.loss.bag_loss`: ``{lost: {topic: n},
    total, method, checked}``), or None for a bag recorded without loss accounting.
    """
    b = as_bag(bag)
    parts = [_file_info(f) for f in b.mcap_files()]
    out: dict[str, Any] = {'path': str(b.path), 'size_bytes': b.size_bytes}
    first = parts[0]
    for k in ('profile', 'library'):
        out[k] = first[k]
    out['indexed'] = all(p['indexed'] for p in parts)
    with_msgs = [p for p in parts if p['message_count']]
    out['start_ns'] = min((p['start_ns'] for p in with_msgs), default=0)
    out['end_ns'] = max((p['end_ns'] for p in with_msgs), default=0)
    out['message_count'] = sum(p['message_count'] for p in parts)
    out['chunk_count'] = sum(p['chunk_count'] for p in parts)
    out['compression'] = sorted({c for p in parts for c in p['compression']})
    scanned = [p for p in parts if not p['indexed']]
    if scanned:
        out['complete'] = all(p.get('complete', True) for p in parts)
        out['truncated_bytes'] = sum(p.get('truncated_bytes', 0) for p in scanned)
        out['scan_error'] = '; '.join(p['scan_error'] for p in scanned if p.get('scan_error'))
    count = out['message_count']
    out['duration_s'] = (out['end_ns'] - out['start_ns']) * 1e-9 if count else 0.0
    topics: dict[str, dict[str, Any]] = {}
    for p in parts:
        for t in p['topics']:
            have = topics.get(t['name'])
            if have is None:
                topics[t['name']] = dict(t)
                continue
            have['count'] += t['count']
            spans = [x for x in (have['_span'], t['_span']) if x is not None]
            have['_span'] = (min(x[0] for x in spans), max(x[1] for x in spans)) if spans \
                else None
    for t in topics.values():
        span = t.pop('_span')
        t['rate_hz'] = _rate(t['count'], span)
        t['service_event'] = is_service_event(t['name'], t['type'])
    if sizes:
        totals: dict[str, int] = {}
        for m in read_messages(b):
            totals[m.topic] = totals.get(m.topic, 0) + len(m.data)
        for t in topics.values():
            t['size_bytes'] = totals.get(t['name'], 0)
    out['topics'] = list(topics.values())
    out['unknown_types'] = sorted({t['type'] or '(no schema)' for t in out['topics']
                                   if not t['decodable']})
    meta: dict[str, Any] = {}
    for p in parts:
        meta.update(p['metadata'])
    if b.metadata is not None:
        meta['rosbag2'] = b.metadata
    out['metadata'] = meta
    rb = meta.get('rosbag2') or {}
    out['files'] = [str(f) for f in b.files]
    out['bag_directory'] = str(b.directory) if b.directory is not None else None
    out['storage_identifier'] = b.storage_id
    out['compression_format'] = b.compression_format
    out['compression_mode'] = b.compression_mode
    out['version'] = int(rb.get('version') or 0) if str(rb.get('version', '0')).isdigit() else 0
    out['ros_distro'] = str(rb.get('ros_distro') or '')
    out['services'] = [{'name': service_name(t['name']), 'type': service_type(t['type']),
                        'topic': t['name'], 'count': t['count']}
                       for t in out['topics'] if t['service_event']]
    out['loss'] = bag_loss.bag_loss(out)
    return out


def _rate(count: int, span: tuple[int, int] | None) -> float:
    if span is not None and count > 1 and span[1] > span[0]:
        return (count - 1) / ((span[1] - span[0]) * 1e-9)
    return 0.0


def _file_info(path: Path) -> dict[str, Any]:
    """
    One MCAP file's part of :func:`bag_info` (topics carry ``_span`` = first/last time).

    Every chunk is checked (:func:`pr_robot_bag.reader.verify_chunks`: CRCs, sizes) and the
    summary (:func:`open_indexed`); anything corrupt raises :class:`CorruptBag` (``bag recover``
    is the salvage); a file cut short is reported (``complete``, ``truncated_bytes``).
    """
    with damaged_as_error(path):
        return _checked_file_info(path)


def _checked_file_info(path: Path) -> dict[str, Any]:
    out: dict[str, Any] = {'path': str(path), 'size_bytes': path.stat().st_size}
    with open(path, 'rb') as f:
        reader, summary = open_indexed(f)
        if summary is not None:
            verify_chunks(f, summary)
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
                span = _channel_time_span(f, summary, cid) if count else None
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
            if res.corrupt:
                more = f' (and {len(res.corrupt) - 1} more)' if len(res.corrupt) > 1 else ''
                raise CorruptBag(f'{path}: {res.corrupt[0]}{more}; `pr-robot bag recover` '
                                 'salvages the intact chunks')
            topics = [_topic_entry(ch, schemas.get(ch.schema_id), counts.get(cid, 0),
                                   (first[cid], last[cid]) if cid in first else None)
                      for cid, ch in sorted(channels.items())]
            meta = parse_metadata_records(metas)
    out['topics'] = topics
    out['metadata'] = meta
    return out


def _topic_entry(ch: Channel, sch: Schema | None, count: int,
                 span: tuple[int, int] | None) -> dict[str, Any]:
    enc = sch.encoding if sch is not None else ''
    return {
        'name': ch.topic,
        'type': sch.name if sch is not None else '',
        'count': int(count),
        'rate_hz': 0.0,
        '_span': span,
        'message_encoding': ch.message_encoding,
        'schema_encoding': enc,
        'type_hash': ch.metadata.get('topic_type_hash', ''),
        'offered_qos_profiles': parse_qos_profiles(ch.metadata.get('offered_qos_profiles', '')),
        'decodable': ch.message_encoding == 'cdr' and enc in ('ros2msg', 'ros2idl')
        and bool(sch is not None and sch.data),
    }


def ns_to_s_text(ns: int) -> str:
    """Integer nanoseconds as exact decimal seconds text (``'12.000000345'``)."""
    sign = '-' if ns < 0 else ''
    ns = abs(int(ns))
    return f'{sign}{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}'


#: ``--sort`` keys, as ``ros2 bag info --sort``.
SORT_KEYS = ('name', 'type', 'count')


def _sorted(items: list[dict[str, Any]], sort: str) -> list[dict[str, Any]]:
    if sort not in SORT_KEYS:
        raise ValueError(f'unknown sort key {sort!r} (one of {", ".join(SORT_KEYS)})')
    return sorted(items, key=lambda t: t[sort])


def topic_names(info: dict[str, Any], sort: str = 'name') -> list[str]:
    """Topic names without the service-event channels (``ros2 bag info -t``)."""
    return [t['name'] for t in _sorted(info['topics'], sort) if not t.get('service_event')]


def format_info(info: dict[str, Any], sort: str = 'name', verbose: bool = False) -> str:
    """
    Render :func:`bag_info` as ``ros2 bag info`` does (rosbag2_py ``format_bag_meta_data``).

    Its lines in its order (files one per line, topics then services, each sorted by
    ``sort``; ``Messages`` without service events), then what it does not show: the profile
    (and whether the file was finished), chunks, each topic's rate, and ``custom_data`` in one
    line (every key with ``verbose``, which also adds each topic's size contribution).
    """
    pad = ' ' * 19
    files = info.get('files') or [info['path']]
    base = info.get('bag_directory')
    names = [os.path.relpath(f, base) if base else f for f in files]
    service_msgs = sum(s['count'] for s in info.get('services', []))
    lines = [f'Files:             {names[0]}'] + [pad + n for n in names[1:]]
    lines += [
        f'Bag size:          {_human_size(info["size_bytes"])}',
        f'Storage id:        {info.get("storage_identifier", "mcap")}'
        + (f' (file compression: {info["compression_format"]})'
           if info.get('compression_mode') else ''),
        f'ROS Distro:        {info.get("ros_distro") or "unknown"}',
        f'Duration:          {ns_to_s_text(info["end_ns"] - info["start_ns"])}s',
        f'Start:             {_stamp(info["start_ns"])}',
        f'End:               {_stamp(info["end_ns"])}',
        f'Messages:          {info["message_count"] - service_msgs}',
    ]
    width = max((len(t['name']) for t in info['topics']), default=0)
    topics = [t for t in _sorted(info['topics'], sort) if not t.get('service_event')]
    for i, t in enumerate(topics):
        label = 'Topic information: ' if i == 0 else pad
        extra = '' if t['decodable'] else ' | UNKNOWN TYPE (no ros2msg schema)'
        size = _size_part(t, verbose)
        lines.append(f'{label}Topic: {t["name"]:<{width}} | Type: {t["type"] or "?"} | '
                     f'Count: {t["count"]} | Rate: {t["rate_hz"]:.1f} Hz | {size}'
                     f'Serialization Format: {t["message_encoding"]}{extra}')
    if not topics:
        lines.append('Topic information: ')
    services = _sorted(info.get('services', []), sort)
    lines.append(f'Service:           {len(services)}')
    by_topic = {t['name']: t for t in info['topics']}
    for i, sv in enumerate(services):
        label = 'Service information: ' if i == 0 else pad + '  '
        t = by_topic[sv['topic']]
        size = _size_part(t, verbose)
        lines.append(f'{label}Service: {sv["name"]} | Type: {sv["type"]} | '
                     f'Event Count: {sv["count"]} | {size}'
                     f'Serialization Format: {t["message_encoding"]}')
    if not services:
        lines.append('Service information: ')
    lines.append(f'Profile:           {info.get("profile", "")}'
                 + ('' if info.get('indexed', True)
                    else '   (NOT FINISHED: scanned, run `bag recover`)'))
    lines.append(f'Chunks:            {info.get("chunk_count", 0)} '
                 f'({", ".join(c or "none" for c in info.get("compression", [])) or "-"})')
    loss = info.get('loss')
    if loss is not None:
        lines.append(f'Lost:              {bag_loss.summary_line(loss)}')
    rb = info['metadata'].get('rosbag2', {})
    custom = rb.get('custom_data') if isinstance(rb, dict) else None
    if isinstance(custom, dict) and custom:
        keys = sorted(custom)
        if verbose:
            lines.append('Custom data:')
            lines.extend(f'  {k}: {custom[k]}' for k in keys)
        else:
            shown = [k for k in ('case', 'seed', 'source') if k in custom]
            text = ', '.join(f'{k}={custom[k]}' for k in shown)
            lines.append(f'Custom data:       {len(keys)} keys'
                         + (f' ({text})' if text else '') + ' (--verbose lists them)')
    others = [k for k in info['metadata'] if k != 'rosbag2']
    for k in others:
        lines.append(f'Metadata record {k!r}: {len(info["metadata"][k])} keys')
    return '\n'.join(lines)


def _size_part(topic: dict[str, Any], verbose: bool) -> str:
    """``Size Contribution: ... | `` of ``ros2 bag info --verbose`` (sizes read with it)."""
    if verbose and 'size_bytes' in topic:
        return f'Size Contribution: {_human_size(topic["size_bytes"])} | '
    return ''


def _human_size(n: float) -> str:
    """rosbag2's ``format_file_size``: B without decimals, then KiB ... TiB with one."""
    units = ('B', 'KiB', 'MiB', 'GiB', 'TiB')
    k = 0
    while n >= 1024 and k < 4:
        n /= 1024
        k += 1
    return f'{n:.0f} B' if k == 0 else f'{n:.1f} {units[k]}'


def _stamp(t_ns: int) -> str:
    """``Oct 17 2023 05:57:43.121459207 (1697522263.121459207)``; UTC, or sim time."""
    exact = ns_to_s_text(t_ns)
    if abs(t_ns) < 10 ** 17:  # before 1973: a sim clock (seconds since the sim started)
        return f'{t_ns * 1e-9:.3f} s (sim time) ({exact})'
    sec, frac = exact.split('.')
    return time.strftime('%b %e %Y %H:%M:%S', time.gmtime(int(sec))) + f'.{frac} UTC ({exact})'



