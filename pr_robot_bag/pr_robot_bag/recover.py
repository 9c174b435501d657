"""
``bag recover``: rewrite every complete chunk of a crashed or truncated file into a finished,
indexed one; no ROS import.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from mcap.records import (
    Attachment,
    Channel,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.writer import CompressionType, Writer
import yaml

from pr_robot_bag.metadata import (
    TopicRecord,
    bag_metadata,
    parse_qos_profiles,
    serialized_metadata,
)
from pr_robot_bag.outputs import atomic_dir, atomic_file, check_output
from pr_robot_bag.reader import ScanResult, scan_records
from pr_robot_bag.writer import DEFAULT_CHUNK_SIZE, LIBRARY, UnbufferedFile

# ----------------------------------------------------------------------------------------------
# recover
# ----------------------------------------------------------------------------------------------


def recover(src: str | os.PathLike, dst: str | os.PathLike,
            chunk_size: int = DEFAULT_CHUNK_SIZE, overwrite: bool = False) -> dict[str, Any]:
    """
    Rewrite ``src`` (e.g. cut short by a crash) into a finished, indexed MCAP ``dst``.

    Streams ``src`` with :func:`scan_records`: every schema, channel, message, attachment and
    metadata record in a complete chunk or record is copied in file order; the ``rosbag2``
    record is rewritten with the recovered counts (its other fields, such as ``custom_data``,
    are kept). Returns ``{messages, chunks, bad_chunks, truncated_bytes, complete, topics}``.

    ``dst`` is never ``src`` (by inode: a hard link or symlink to it is refused too) and an
    existing ``dst`` is replaced only if ``overwrite``; it is written to a temporary file beside
    it and moved into place when finished (:mod:`pr_robot_bag.outputs`).
    """
    src, dst = Path(src), Path(dst)
    check_output(dst, [src], overwrite)
    with atomic_file(dst, overwrite) as tmp:
        os.unlink(tmp)  # UnbufferedFile creates it exclusively
        return _recover_into(src, tmp, dst.name, chunk_size)


def _recover_into(src: Path, tmp: Path, name: str, chunk_size: int) -> dict[str, Any]:
    res = ScanResult()
    out_file = UnbufferedFile(tmp)
    w = Writer(out_file, chunk_size=chunk_size, compression=CompressionType.ZSTD,
               enable_data_crcs=True)
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    counts: dict[int, int] = {}
    rosbag2_meta: dict[str, Any] | None = None
    rosbag2_extra: dict[str, str] = {}
    t0: int | None = None
    t1 = 0
    started = False
    try:
        with open(src, 'rb') as f:
            for rec in scan_records(f, res):
                if isinstance(rec, Header):
                    w.start(profile=rec.profile, library=rec.library or LIBRARY)
                    started = True
                    continue
                if not started:
                    w.start(profile='ros2', library=LIBRARY)
                    started = True
                if isinstance(rec, Schema):
                    if rec.id not in schema_map and rec.id != 0:
                        schemas[rec.id] = rec
                        schema_map[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
                elif isinstance(rec, Channel):
                    if rec.id not in channel_map:
                        sid = schema_map.get(rec.schema_id, 0)
                        channels[rec.id] = rec
                        channel_map[rec.id] = w.register_channel(
                            rec.topic, rec.message_encoding, sid, dict(rec.metadata))
                elif isinstance(rec, Message):
                    cid = channel_map.get(rec.channel_id)
                    if cid is None:
                        continue
                    w.add_message(cid, rec.log_time, rec.data, rec.publish_time, rec.sequence)
                    counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
                    t0 = rec.log_time if t0 is None else min(t0, rec.log_time)
                    t1 = max(t1, rec.log_time)
                elif isinstance(rec, Metadata):
                    if rec.name == 'rosbag2' and 'serialized_metadata' in rec.metadata:
                        try:
                            rosbag2_meta = yaml.safe_load(rec.metadata['serialized_metadata'])
                        except yaml.YAMLError:
                            rosbag2_meta = None
                        rosbag2_extra = {k: v for k, v in rec.metadata.items()
                                         if k != 'serialized_metadata'}
                    else:
                        w.add_metadata(rec.name, dict(rec.metadata))
                elif isinstance(rec, Attachment):
                    w.add_attachment(rec.create_time, rec.log_time, rec.name, rec.media_type,
                                     rec.data)
        if not started:
            w.start(profile='ros2', library=LIBRARY)
        if rosbag2_meta is not None or channels:
            topics = []
            by_name = {}
            if isinstance(rosbag2_meta, dict):
                for entry in rosbag2_meta.get('topics_with_message_count') or []:
                    tm = entry.get('topic_metadata') or {}
                    by_name[tm.get('name')] = tm
            for cid, ch in channels.items():
                sch = schemas.get(ch.schema_id)
                tm = by_name.get(ch.topic, {})
                qos = parse_qos_profiles(tm.get('offered_qos_profiles')) or parse_qos_profiles(
                    ch.metadata.get('offered_qos_profiles', ''))
                topics.append(TopicRecord(ch.topic, sch.name if sch else '', cid, qos,
                                          ch.metadata.get('topic_type_hash', ''),
                                          counts.get(cid, 0)))
            old = rosbag2_meta if isinstance(rosbag2_meta, dict) else {}
            meta = bag_metadata(topics, name, t0 or 0, t1,
                                salvage_custom_data(old.get('custom_data'), res.bad_chunks,
                                                    res.truncated_bytes),
                                old.get('ros_distro'))
            data = serialized_metadata(meta)
            data.update(rosbag2_extra)
            w.add_metadata('rosbag2', data)
        w.finish()
    finally:
        out_file.close()
    return {'messages': sum(counts.values()), 'chunks': res.chunks,
            'bad_chunks': res.bad_chunks, 'truncated_bytes': res.truncated_bytes,
            'complete': res.complete, 'error': res.error,
            'topics': {ch.topic: counts.get(cid, 0) for cid, ch in channels.items()}}




def salvage_custom_data(custom: Any, bad_chunks: int, truncated_bytes: int) -> dict[str, Any]:
    """
    ``custom`` (the source's custom_data) plus what the salvage dropped, so the loss is in the
    recovered bag too: ``recover.corrupt_chunks_skipped`` and ``recover.truncated_bytes`` when
    non-zero (``bag info``'s ``Lost:`` line shows them).
    """
    out = dict(custom) if isinstance(custom, dict) else {}
    if bad_chunks:
        out['recover.corrupt_chunks_skipped'] = str(int(bad_chunks))
    if truncated_bytes:
        out['recover.truncated_bytes'] = str(int(truncated_bytes))
    return out


def recover_bag(bag: Any, dst: str | os.PathLike | None = None,
                chunk_size: int = DEFAULT_CHUNK_SIZE, overwrite: bool = False
                ) -> dict[str, Any]:
    """
    :func:`recover` a whole bag (:func:`pr_robot_bag.bag.open_bag`'s input).

    A single ``.mcap`` file goes to ``dst`` (default ``<stem>.recovered.mcap`` beside it); a bag
    directory or split bag to the bag directory ``dst`` (default ``<name>.recovered`` beside it),
    each file recovered under its own name, with a new ``metadata.yaml`` (custom_data kept).
    An existing output is replaced only if ``overwrite``, an input never (by inode), and the
    output appears only when complete (:mod:`pr_robot_bag.outputs`). Returns
    :func:`recover`'s counts summed over the files, plus ``output`` and ``files``.
    """
    from pr_robot_bag.bag import as_bag

    b = as_bag(bag)
    sources = b.mcap_files()
    single = b.directory is None and len(b.files) == 1
    if single:
        src = b.files[0]
        stem = src.name[:-len('.zstd')] if src.name.endswith('.zstd') else src.name
        stem = stem[:-len('.mcap')] if stem.endswith('.mcap') else Path(stem).stem
        out = Path(dst) if dst is not None else src.with_name(stem + '.recovered.mcap')
        check_output(out, [*b.files, *sources], overwrite)
        res = recover(sources[0], out, chunk_size, overwrite)
        res.update(output=str(out), files=[str(out)])
        return res
    base = b.directory if b.directory is not None else b.files[0].parent / b.files[0].stem
    out = Path(dst) if dst is not None else base.with_name(base.name + '.recovered')
    inputs = [*b.files, *sources] + ([b.directory] if b.directory is not None else [])
    check_output(out, inputs, overwrite, directory=True)
    with atomic_dir(out, overwrite) as tmp:
        total = _recover_files(b, sources, tmp, chunk_size)
    total.update(output=str(out), files=[str(out / Path(f).name) for f in total['files']])
    return total


def _recover_files(b: Any, sources: list[Path], out: Path, chunk_size: int) -> dict[str, Any]:
    from pr_robot_bag.info import bag_info
    from pr_robot_bag.writer import write_metadata_file

    total: dict[str, Any] = {'messages': 0, 'chunks': 0, 'bad_chunks': 0, 'truncated_bytes': 0,
                             'complete': True, 'error': '', 'topics': {}}
    written = []
    for named, src in zip(b.files, sources):
        name = named.name[:-len('.zstd')] if named.name.endswith('.zstd') else named.name
        if not name.endswith('.mcap'):
            name = Path(name).stem + '.mcap'
        res = recover(src, out / name, chunk_size)
        written.append(out / name)
        for k in ('messages', 'chunks', 'bad_chunks', 'truncated_bytes'):
            total[k] += res[k]
        total['complete'] = total['complete'] and res['complete']
        total['error'] = '; '.join(e for e in (total['error'], res['error']) if e)
        for t, n in res['topics'].items():
            total['topics'][t] = total['topics'].get(t, 0) + n
    info = bag_info(written)
    old = info['metadata'].get('rosbag2') or {}
    old = b.metadata or old
    topics = [TopicRecord(t['name'], t['type'], 0, t.get('offered_qos_profiles') or [],
                          t['type_hash'], t['count']) for t in info['topics']]
    meta = bag_metadata(topics, written[0].name, info['start_ns'], info['end_ns'],
                        salvage_custom_data(old.get('custom_data'), total['bad_chunks'],
                                            total['truncated_bytes']),
                        old.get('ros_distro'))
    meta['relative_file_paths'] = [w.name for w in written]
    meta['files'] = []
    for w in written:
        fi = bag_info(w)
        meta['files'].append({
            'path': w.name,
            'starting_time': {'nanoseconds_since_epoch': int(fi['start_ns'])},
            'duration': {'nanoseconds': int(fi['end_ns'] - fi['start_ns'])
                         if fi['message_count'] else 0},
            'message_count': int(fi['message_count'])})
    write_metadata_file(out, meta)
    total['files'] = [str(w) for w in written]
    return total
