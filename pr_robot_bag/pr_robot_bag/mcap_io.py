"""
Write and read rosbag2-compatible MCAP files; no ROS import.

A file written by :class:`BagWriter` carries what rosbag2's MCAP storage plugin (Jazzy,
``rosbag2_storage_mcap/src/mcap_storage.cpp``) writes, so ``ros2 bag info/play`` and Foxglove
can open it:

- header profile ``ros2``;
- one schema per type, name ``pkg/msg/Type``, encoding ``ros2msg``, data = the root ``.msg`` text
  followed by every dependency as ``\\n`` + 80 ``=`` + ``\\nMSG: pkg/Type\\n`` + its text
  (:func:`message_definition`, the algorithm of rosbag2's
  ``local_message_definition_source.cpp``);
- one channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles`` (YAML,
  metadata version 9 string policies) and ``topic_type_hash`` (``RIHS01_...``);
- messages with ``log_time`` = receive time, ``publish_time`` = the publisher's timestamp,
  ``sequence`` = 0;
- a ``rosbag2`` metadata record whose ``serialized_metadata`` is the YAML of rosbag2's
  BagMetadata (version 9, ``custom_data`` holds the run's parameters), written at open and again
  at :meth:`BagWriter.finish`;
- zstd chunks with message indexes, a chunk index, Statistics and summary offsets.

Crash loss is bounded: a chunk is closed and handed to the OS when it holds
:data:`DEFAULT_CHUNK_SIZE` bytes of records or when :data:`DEFAULT_FLUSH_PERIOD_S` of wall time has
passed since the last flush, whichever comes first, and the file is written without a user-space
buffer. A SIGKILL therefore loses at most the open chunk; :func:`recover` rewrites every complete
chunk of such a file into a finished, indexed one.

Times are integer nanoseconds here (the MCAP boundary); topics are ROS names (``/joint_states``).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
import io
import json
import math
import os
from pathlib import Path
import re
import struct
import sys
import time
from typing import Any, BinaryIO, Callable, Iterable, Iterator, NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
)
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer
import yaml

#: Bytes of serialized records per chunk (before compression). 64 KiB is about 0.25 s of the
#: suite's 1 kHz joint_states + effort command traffic, so a SIGKILL loses at most that much.
DEFAULT_CHUNK_SIZE = 64 * 1024
#: Wall-clock seconds after which an open chunk is closed even if it is not full, so slow topics
#: (plans, status) are on disk within this time too.
DEFAULT_FLUSH_PERIOD_S = 1.0
#: rosbag2 BagMetadata version written (Jazzy).
METADATA_VERSION = 9
MCAP_MAGIC = b'\x89MCAP0\r\n'
DEFINITION_DELIMITER = '=' * 80
LIBRARY = 'pr_robot_bag.mcap_io'

# rosbag2's list (local_message_definition_source.cpp): these are never looked up as files.
PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'})
# Field type at the start of a line, array suffix stripped (rosbag2's MSG_FIELD_TYPE_REGEX).
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_ROS_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_2 = re.compile(rf'^({_ROS_NAME})/({_ROS_NAME})$')
_TYPE_3 = re.compile(rf'^({_ROS_NAME})/({_ROS_NAME})/({_ROS_NAME})$')

# ----------------------------------------------------------------------------------------------
# Interface files: definitions and type hashes
# ----------------------------------------------------------------------------------------------


def share_dirs(search_prefixes: Iterable[str] | None = None) -> list[Path]:
    """
    Return the ``share`` directories searched for interface files, in order.

    Each ``AMENT_PREFIX_PATH`` entry first (as ``ament_index`` does), then ``sys.prefix`` (the
    venv the ROS wheels and the suite's interfaces are installed into).
    """
    if search_prefixes is None:
        prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
        prefixes.append(sys.prefix)
    else:
        prefixes = list(search_prefixes)
    out: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / 'share'
        if share not in out:
            out.append(share)
    return out


def split_type(type_name: str) -> tuple[str, str, str]:
    """
    Split ``pkg/msg/Type`` or ``pkg/Type`` into ``(pkg, 'msg', 'Type')``.

    Raises ``ValueError`` for a name rosbag2 would not understand either.
    """
    m = _TYPE_3.match(type_name)
    if m:
        return m.group(1), m.group(2), m.group(3)
    m = _TYPE_2.match(type_name)
    if m:
        return m.group(1), 'msg', m.group(2)
    raise ValueError(f'not a ROS interface type name: {type_name!r}')


def find_interface_file(type_name: str, ext: str,
                        search_prefixes: Iterable[str] | None = None) -> Path | None:
    """Return ``share/<pkg>/<ns>/<Type><ext>`` from the first prefix that has it, or None."""
    pkg, ns, name = split_type(type_name)
    for share in share_dirs(search_prefixes):
        cand = share / pkg / ns / f'{name}{ext}'
        if cand.is_file():
            return cand
    return None


def _msg_dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _MSG_FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in PRIMITIVE_TYPES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)


def _idl_dependencies(text: str) -> list[str]:
    return sorted({m.group(1) for m in _IDL_INCLUDE.finditer(text)})


class DefinitionNotFound(LookupError):
    """An interface file needed for a definition is not installed."""


def message_definition(type_name: str,
                       search_prefixes: Iterable[str] | None = None) -> tuple[str, str]:
    """
    Return ``(encoding, text)`` of the schema rosbag2 writes for ``type_name``.

    ``ros2msg``: the root ``.msg`` text, then depth-first every dependency not yet written
    (sorted per level) as ``'\\n' + '=' * 80 + '\\nMSG: ' + dep + '\\n' + dep_text``, ``dep``
    being the field type as written (``std_msgs/Header``). If some ``.msg`` is missing, the
    ``.idl`` files are used the same way (``ros2idl``, every block with an ``IDL:`` delimiter);
    if neither works, ``('unknown', '')`` (rosbag2 does the same).
    """
    for fmt, ext, label in (('ros2msg', '.msg', 'MSG'), ('ros2idl', '.idl', 'IDL')):
        seen: set[str] = set()
        cache: dict[str, str] = {}

        def load(name: str, ext: str = ext) -> str:
            if name not in cache:
                path = find_interface_file(name, ext, search_prefixes)
                if path is None:
                    raise DefinitionNotFound(name)
                cache[name] = path.read_text(encoding='utf-8')
            return cache[name]

        def append(name: str, depth: int, fmt: str = fmt, label: str = label) -> str:
            if depth <= 0:
                raise RecursionError(f'definition of {type_name} nests too deep')
            text = load(name)
            pkg = split_type(name)[0]
            deps = _msg_dependencies(text, pkg) if fmt == 'ros2msg' else _idl_dependencies(text)
            out = text
            for dep in deps:
                if dep not in seen:
                    seen.add(dep)
                    out += f'\n{DEFINITION_DELIMITER}\n{label}: {dep}\n' + append(dep, depth - 1)
            return out

        try:
            text = append(type_name, 50)
        except DefinitionNotFound:
            continue
        except ValueError:
            return 'unknown', ''
        if fmt == 'ros2idl':
            text = f'{DEFINITION_DELIMITER}\nIDL: {type_name}\n' + text
        return fmt, text
    return 'unknown', ''


def topic_type_hash(type_name: str, search_prefixes: Iterable[str] | None = None) -> str:
    """
    Return the ``RIHS01_<sha256 hex>`` hash of ``type_name`` or ``''`` if it is not installed.

    Read from ``share/<pkg>/msg/<Type>.json`` (``type_hashes[0].hash_string``), the file rosidl
    generates; it equals what DDS endpoint info reports.
    """
    try:
        path = find_interface_file(type_name, '.json', search_prefixes)
    except ValueError:
        return ''
    if path is None:
        return ''
    try:
        doc = json.loads(path.read_text(encoding='utf-8'))
        full = '/'.join(split_type(type_name))
        for entry in doc.get('type_hashes', []):
            if entry.get('type_name') == full:
                return str(entry['hash_string'])
        return str(doc['type_hashes'][0]['hash_string'])
    except (OSError, ValueError, KeyError, IndexError):
        return ''


# ----------------------------------------------------------------------------------------------
# QoS profiles (rosbag2 metadata version 9 encoding)
# ----------------------------------------------------------------------------------------------

#: rmw's RMW_DURATION_INFINITE in nanoseconds ({sec: 9223372036, nsec: 854775807}).
DURATION_INFINITE_NS = 2 ** 63 - 1


def _duration(ns: int) -> dict[str, int]:
    ns = int(ns)
    if ns < 0 or ns >= DURATION_INFINITE_NS:
        ns = DURATION_INFINITE_NS
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_profile(history: str = 'unknown', depth: int = 0, reliability: str = 'reliable',
                durability: str = 'volatile', deadline_ns: int = 0, lifespan_ns: int = 0,
                liveliness: str = 'automatic', liveliness_lease_duration_ns: int = 0,
                avoid_ros_namespace_conventions: bool = False) -> dict[str, Any]:
    """
    Return one offered QoS profile as rosbag2 (metadata v9) serializes it.

    Policies are rmw's strings (``keep_last|keep_all|system_default|unknown``,
    ``reliable|best_effort|...``, ``volatile|transient_local|...``,
    ``automatic|manual_by_topic|...``); durations are nanoseconds, given as ``{sec, nsec}``,
    0 = unspecified. Every key is present, because rosbag2's decoder reads each one
    (``rosbag2_storage/src/rosbag2_storage/qos.cpp``). Endpoint info from DDS has history
    ``unknown`` and depth 0, which is what rosbag2 records too.
    """
    return {
        'history': str(history),
        'depth': int(depth),
        'reliability': str(reliability),
        'durability': str(durability),
        'deadline': _duration(deadline_ns),
        'lifespan': _duration(lifespan_ns),
        'liveliness': str(liveliness),
        'liveliness_lease_duration': _duration(liveliness_lease_duration_ns),
        'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions),
    }


def qos_profiles_yaml(profiles: list[dict[str, Any]]) -> str:
    """Return the ``offered_qos_profiles`` channel-metadata string: a YAML sequence of maps."""
    if not profiles:
        return ''
    return yaml.safe_dump(list(profiles), sort_keys=False, default_flow_style=False)


# ----------------------------------------------------------------------------------------------
# Writer
# ----------------------------------------------------------------------------------------------


class _UnbufferedFile:
    """
    A write-only file without a user-space buffer, so every finished chunk reaches the OS.

    ``mcap.Writer`` wraps raw files in a ``BufferedWriter``; this object is not a ``RawIOBase``,
    so it is used as is. Writes happen per record batch (a chunk, its indexes), not per message.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self._fd = os.open(os.fspath(path), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass
class TopicRecord:
    """What the writer knows about one recorded topic."""

    name: str
    type: str
    channel_id: int
    qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_hash: str = ''
    count: int = 0


def bag_metadata(topics: Iterable[TopicRecord], file_name: str, start_ns: int, end_ns: int,
                 custom_data: dict[str, str] | None = None,
                 ros_distro: str | None = None) -> dict[str, Any]:
    """
    Return rosbag2's BagMetadata (version 9) as a plain dict, the ``serialized_metadata`` map.

    Mirrors ``rosbag2_storage/yaml.hpp``: in v9 each topic's ``offered_qos_profiles`` is a YAML
    sequence (in the channel metadata it is a string), and ``custom_data`` is a map of strings.
    """
    topics = list(topics)
    count = sum(t.count for t in topics)
    duration = max(0, end_ns - start_ns) if count else 0
    start = start_ns if count else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': int(duration)},
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': int(count),
        'topics_with_message_count': [{
            'topic_metadata': {
                'name': t.name,
                'type': t.type,
                'serialization_format': 'cdr',
                'offered_qos_profiles': list(t.qos_profiles),
                'type_description_hash': t.type_hash,
            },
            'message_count': int(t.count),
        } for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [file_name],
        'files': [{
            'path': file_name,
            'starting_time': {'nanoseconds_since_epoch': int(start)},
            'duration': {'nanoseconds': int(duration)},
            'message_count': int(count),
        }],
        'custom_data': {str(k): str(v) for k, v in (custom_data or {}).items()},
        'ros_distro': ros_distro if ros_distro is not None else os.environ.get('ROS_DISTRO',
                                                                                'jazzy'),
    }


def _serialized_metadata(meta: dict[str, Any]) -> dict[str, str]:
    return {'serialized_metadata': yaml.safe_dump(meta, sort_keys=False)}


class BagWriter:
    """
    Write one rosbag2-compatible MCAP file (see the module docstring for the records).

    Parameters
    ----------
    path
        Output file (``.mcap``; parent directories are created) or a binary stream.
    custom_data
        String map stored in the ``rosbag2`` record's ``custom_data`` (the run's parameters).
    chunk_size
        Bytes of records per chunk before compression; bounds what a crash loses.
    flush_period_s
        Wall seconds after which a non-empty open chunk is closed anyway.
    compression
        ``'zstd'`` (default), ``'lz4'`` or ``''``.
    search_prefixes
        Install prefixes searched for ``share/<pkg>/msg`` files; default AMENT_PREFIX_PATH +
        ``sys.prefix``.

    """

    def __init__(self, path: str | os.PathLike | BinaryIO,
                 custom_data: dict[str, Any] | None = None, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 flush_period_s: float = DEFAULT_FLUSH_PERIOD_S, compression: str = 'zstd',
                 search_prefixes: Iterable[str] | None = None,
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        if hasattr(path, 'write'):  # a binary stream (tests: io.BytesIO); not closed by us
            self.path = Path(getattr(path, 'name', None) or 'stream.mcap')
            self._file = path
            self._owns_file = False
        else:
            self.path = Path(path)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = _UnbufferedFile(self.path)
            self._owns_file = True
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.chunk_size = int(chunk_size)
        self.flush_period_s = float(flush_period_s)
        self._search = list(search_prefixes) if search_prefixes is not None else None
        self._monotonic = monotonic
        comp = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                '': CompressionType.NONE, 'none': CompressionType.NONE}[compression]
        self._writer = Writer(self._file, chunk_size=self.chunk_size, compression=comp)
        self._writer.start(profile='ros2', library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, TopicRecord] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._pending = 0
        self._last_flush = self._monotonic()
        self._finished = False
        self._writer.add_metadata('rosbag2', _serialized_metadata(self._metadata()))

    # -- registration ----------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str,
                  qos_profiles: list[dict[str, Any]] | None = None,
                  definition: tuple[str, str] | None = None,
                  type_hash: str | None = None) -> TopicRecord:
        """
        Register ``name`` of ``type_name`` (once; a second call returns the first record).

        ``definition`` = ``(encoding, text)`` overrides the lookup of :func:`message_definition`;
        ``type_hash`` overrides :func:`topic_type_hash`.
        """
        if self._finished:
            raise RuntimeError('writer is finished')
        if name in self.topics:
            return self.topics[name]
        if type_name not in self._schemas:
            enc, text = definition or message_definition(type_name, self._search)
            self._schemas[type_name] = self._writer.register_schema(
                type_name, enc, text.encode('utf-8'))
        h = type_hash if type_hash is not None else topic_type_hash(type_name, self._search)
        profiles = list(qos_profiles or [])
        cid = self._writer.register_channel(
            name, 'cdr', self._schemas[type_name],
            {'offered_qos_profiles': qos_profiles_yaml(profiles), 'topic_type_hash': h})
        rec = TopicRecord(name, type_name, cid, profiles, h)
        self.topics[name] = rec
        return rec

    # -- data ------------------------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message of a registered ``topic``; bytes are untouched."""
        if self._finished:
            return
        rec = self.topics[topic]
        log_time_ns = int(log_time_ns)
        self._writer.add_message(rec.channel_id, log_time_ns, bytes(data),
                                 int(publish_time_ns if publish_time_ns is not None
                                     else log_time_ns), 0)
        rec.count += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns,
                                                                        log_time_ns)
        self._end_ns = max(self._end_ns, log_time_ns)
        self._pending += 1
        self.maybe_flush()

    def maybe_flush(self) -> bool:
        """Close the open chunk if it is older than ``flush_period_s``; return True if it did."""
        if self._finished or not self._pending:
            return False
        now = self._monotonic()
        if now - self._last_flush < self.flush_period_s:
            return False
        self.flush()
        return True

    def flush(self) -> None:
        """Close the open chunk now and hand it to the OS (no fsync)."""
        if self._finished:
            return
        self._writer.flush()
        self._pending = 0
        self._last_flush = self._monotonic()

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return sum(t.count for t in self.topics.values())

    def _metadata(self) -> dict[str, Any]:
        return bag_metadata(self.topics.values(), self.path.name, self._start_ns or 0,
                            self._end_ns, self.custom_data)

    def finish(self) -> None:
        """Write the final ``rosbag2`` record, summary and footer and close. Idempotent."""
        if self._finished:
            return
        self._finished = True
        try:
            self._writer.add_metadata('rosbag2', _serialized_metadata(self._metadata()))
            self._writer.finish()
        finally:
            if self._owns_file:
                self._file.close()

    close = finish

    @property
    def finished(self) -> bool:
        """True once :meth:`finish` ran."""
        return self._finished

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.finish()


# ----------------------------------------------------------------------------------------------
# Tolerant record scanner (truncated files) and readers
# ----------------------------------------------------------------------------------------------

_RECORD_READERS: dict[int, Any] = {
    Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel, Opcode.CHUNK: Chunk, Opcode.METADATA: Metadata,
    Opcode.ATTACHMENT: Attachment, Opcode.DATA_END: DataEnd,
}


@dataclass
class ScanResult:
    """Counters filled while :func:`scan_records` walks a file."""

    complete: bool = False        # reached the footer
    chunks: int = 0               # complete chunks read
    bad_chunks: int = 0           # chunks whose data failed to decompress or check
    truncated_bytes: int = 0      # bytes after the last complete record
    end_offset: int = 0           # offset just after the last complete record
    error: str = ''


def scan_records(stream: BinaryIO, result: ScanResult | None = None) -> Iterator[Any]:
    """
    Yield MCAP records in file order, tolerating a file cut off anywhere.

    Walks opcode + length prefixes; a record whose bytes are not all there ends the walk (the
    rest counts as ``truncated_bytes``). Chunks are checked (CRC when present) and broken up
    into their schema/channel/message records; a corrupt chunk is skipped and counted. Index
    and summary records are not yielded (schemas/channels repeated in the summary are).
    """
    res = result if result is not None else ScanResult()
    magic = stream.read(len(MCAP_MAGIC))
    if magic != MCAP_MAGIC:
        res.error = 'not an MCAP file (bad magic)'
        raise ValueError(res.error)
    offset = len(MCAP_MAGIC)
    res.end_offset = offset
    while True:
        head = stream.read(9)
        if len(head) < 9:
            res.truncated_bytes = len(head)
            break
        opcode, length = struct.unpack('<BQ', head)
        body = stream.read(length) if length < (1 << 40) else b''
        if len(body) < length:
            res.truncated_bytes = 9 + len(body)
            break
        offset += 9 + length
        res.end_offset = offset
        cls = _RECORD_READERS.get(opcode)
        if cls is None and opcode != Opcode.MESSAGE:
            continue
        try:
            rds = ReadDataStream(io.BytesIO(body))
            rec = Message.read(rds, length) if opcode == Opcode.MESSAGE else cls.read(rds)
        except Exception as exc:  # a malformed record ends the useful part of the file
            res.error = f'malformed record (opcode {opcode}) at {offset - 9 - length}: {exc}'
            break
        if isinstance(rec, Chunk):
            try:
                inner = breakup_chunk(rec, validate_crc=True)
            except Exception as exc:  # bad compression data or CRC: skip this chunk only
                res.bad_chunks += 1
                res.error = f'bad chunk at {offset - 9 - length}: {exc}'
                continue
            res.chunks += 1
            yield from inner
        elif isinstance(rec, Footer):
            res.complete = True
            yield rec
            break
        else:
            yield rec


class BagMessage(NamedTuple):
    """One recorded message: ROS topic, type, times in ns and the CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


def _open_indexed(f: BinaryIO):
    """Return ``(reader, summary)`` if ``f`` is a finished MCAP, else ``(None, None)``."""
    try:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            return None, None
        return reader, summary
    except Exception:  # truncated or not indexed: callers fall back to scan_records
        f.seek(0)
        return None, None


def _scan_messages(f: BinaryIO, topics: set[str] | None,
                   result: ScanResult | None = None) -> list[BagMessage]:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    out: list[BagMessage] = []
    for rec in scan_records(f, result):
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Message):
            ch = channels.get(rec.channel_id)
            if ch is None or (topics is not None and ch.topic not in topics):
                continue
            sch = schemas.get(ch.schema_id)
            out.append(BagMessage(ch.topic, sch.name if sch else '', rec.log_time,
                                  rec.publish_time, rec.data))
    out.sort(key=lambda m: m.log_time_ns)  # stable: ties keep file order
    return out


def read_messages(path: str | os.PathLike,
                  topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
    """
    Yield :class:`BagMessage` in log-time order (ties in file order).

    Finished files are read through their indexes (only chunks holding wanted topics); a
    truncated or unindexed file is scanned with :func:`scan_records` (everything in complete
    chunks). Either way the messages are read in file order and stably sorted in memory:
    mcap's own log-time-order heap costs ~5x more for files that are already (nearly) in
    order, as recorded files are; memory is about the uncompressed size of the selection.
    """
    wanted = set(topics) if topics is not None else None
    with open(path, 'rb') as f:
        reader, summary = _open_indexed(f)
        if reader is None:
            yield from _scan_messages(f, wanted)
            return
        if summary.chunk_indexes:
            out = list(_indexed_chunk_messages(f, summary, wanted))
        else:  # unchunked file: mcap's reader walks it
            out = [BagMessage(ch.topic, sch.name if sch else '', msg.log_time,
                              msg.publish_time, msg.data)
                   for sch, ch, msg in reader.iter_messages(
                       topics=sorted(wanted) if wanted is not None else None,
                       log_time_order=False)]
    out.sort(key=lambda m: m.log_time_ns)
    yield from out


_MESSAGE_HEAD = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time


def _indexed_chunk_messages(f: BinaryIO, summary: Any,
                            wanted: set[str] | None) -> Iterator[BagMessage]:
    """
    Messages of every chunk (file order) that holds a wanted channel.

    Message records are cut out of the decompressed chunk with ``struct`` directly (about 5x
    faster than building mcap's record objects); chunk records are read with mcap's ``Chunk``.
    """
    chans = {cid: ch for cid, ch in summary.channels.items()
             if wanted is None or ch.topic in wanted}
    types = {cid: (summary.schemas[ch.schema_id].name if ch.schema_id in summary.schemas
                   else '') for cid, ch in chans.items()}
    msg_op = int(Opcode.MESSAGE)
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        if ci.message_index_offsets and not (set(ci.message_index_offsets) & set(chans)):
            continue  # indexed and none of the wanted channels in it
        f.seek(ci.chunk_start_offset)
        opcode, length = struct.unpack('<BQ', f.read(9))
        if opcode != Opcode.CHUNK:
            raise ValueError(f'no chunk at offset {ci.chunk_start_offset}')
        chunk = Chunk.read(ReadDataStream(io.BytesIO(f.read(length))))
        data = _decompress(chunk)
        view = memoryview(data)
        pos, end = 0, len(data)
        while pos + 9 <= end:
            op = data[pos]
            rec_len = int.from_bytes(data[pos + 1:pos + 9], 'little')
            body = pos + 9
            if op == msg_op:
                cid, _, log_t, pub_t = _MESSAGE_HEAD.unpack_from(data, body)
                ch = chans.get(cid)
                if ch is not None:
                    yield BagMessage(ch.topic, types[cid], log_t, pub_t,
                                     bytes(view[body + 22:body + rec_len]))
            pos = body + rec_len


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == 'zstd':
        import zstandard

        return zstandard.decompress(chunk.data, chunk.uncompressed_size)
    if chunk.compression == 'lz4':
        import lz4.frame

        return lz4.frame.decompress(chunk.data)
    if chunk.compression == '':
        return chunk.data
    raise ValueError(f'unsupported chunk compression {chunk.compression!r}')


# ----------------------------------------------------------------------------------------------
# Decoding (mcap-ros2-support's dynamic decoder: works from the schema text alone)
# ----------------------------------------------------------------------------------------------


class DecodedMessage(NamedTuple):
    """A message decoded from its schema text (attributes named as the .msg fields)."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    msg: Any


def decode_messages(path: str | os.PathLike, topics: Iterable[str] | None = None,
                    unknown: dict[str, str] | None = None,
                    decoder_for: Callable[[str], Callable[[bytes], Any] | None] | None = None
                    ) -> Iterator[DecodedMessage]:
    """
    Yield decoded messages in log-time order; topics that cannot be decoded are skipped.

    Each skipped topic is put in ``unknown`` as ``{topic: reason}`` (no schema, an encoding
    other than ``ros2msg``, or a definition mcap-ros2-support cannot parse) instead of raising.
    ``decoder_for(type_name)`` may supply a faster decoder (e.g. rclpy's C deserialiser, about
    10x faster); when it returns None the schema-text decoder of mcap-ros2-support is used.
    """
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    unknown = unknown if unknown is not None else {}
    decoders: dict[str, Callable[[bytes], Any] | None] = {}
    schemas = _schemas_by_topic(path)
    for m in read_messages(path, topics):
        if m.topic not in decoders:
            sch, enc = schemas.get(m.topic, (None, ''))
            dec = None
            try:
                if decoder_for is not None and m.type:
                    dec = decoder_for(m.type)
                if dec is None:
                    dec = factory.decoder_for(enc or 'cdr', sch)
                if dec is None:
                    unknown[m.topic] = (f'type {m.type or "?"}: no ros2msg schema '
                                        f'(encoding {sch.encoding if sch else "none"!r})')
            except Exception as exc:
                unknown[m.topic] = f'type {m.type}: cannot parse definition ({exc})'
            decoders[m.topic] = dec
        dec = decoders[m.topic]
        if dec is None:
            continue
        try:
            obj = dec(m.data)
        except Exception as exc:
            unknown.setdefault(m.topic, f'type {m.type}: decode failed ({exc})')
            continue
        yield DecodedMessage(m.topic, m.type, m.log_time_ns, m.publish_time_ns, obj)


def _schemas_by_topic(path: str | os.PathLike) -> dict[str, tuple[Schema | None, str]]:
    out: dict[str, tuple[Schema | None, str]] = {}
    with open(path, 'rb') as f:
        reader, summary = _open_indexed(f)
        if summary is not None:
            for ch in summary.channels.values():
                out[ch.topic] = (summary.schemas.get(ch.schema_id), ch.message_encoding)
            return out
        schemas: dict[int, Schema] = {}
        for rec in scan_records(f):
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                out.setdefault(rec.topic, (schemas.get(rec.schema_id), rec.message_encoding))
    return out


# ----------------------------------------------------------------------------------------------
# bag info
# ----------------------------------------------------------------------------------------------


def _parse_metadata_records(records: Iterable[Metadata]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for rec in records:
        if rec.name == 'rosbag2' and 'serialized_metadata' in rec.metadata:
            try:
                out['rosbag2'] = yaml.safe_load(rec.metadata['serialized_metadata']) or {}
            except yaml.YAMLError:
                out['rosbag2'] = {'unparsed': rec.metadata['serialized_metadata']}
            for k, v in rec.metadata.items():  # older bags: a separate ROS_DISTRO key
                if k != 'serialized_metadata':
                    out['rosbag2'][k] = v
        else:
            out[rec.name] = dict(rec.metadata)  # later records of a name replace earlier ones
    return out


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
        reader, summary = _open_indexed(f)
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
            meta = _parse_metadata_records(reader.iter_metadata())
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
            meta = _parse_metadata_records(metas)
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


# ----------------------------------------------------------------------------------------------
# recover
# ----------------------------------------------------------------------------------------------


def recover(src: str | os.PathLike, dst: str | os.PathLike,
            chunk_size: int = DEFAULT_CHUNK_SIZE) -> dict[str, Any]:
    """
    Rewrite ``src`` (e.g. cut short by a crash) into a finished, indexed MCAP ``dst``.

    Streams ``src`` with :func:`scan_records`: every schema, channel, message, attachment and
    metadata record in a complete chunk or record is copied in file order; the ``rosbag2``
    record is rewritten with the recovered counts (its other fields, such as ``custom_data``,
    are kept). Returns ``{messages, chunks, bad_chunks, truncated_bytes, complete, topics}``.
    """
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise ValueError('recover needs a different output file')
    res = ScanResult()
    dst.parent.mkdir(parents=True, exist_ok=True)
    out_file = _UnbufferedFile(dst)
    w = Writer(out_file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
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
                qos = tm.get('offered_qos_profiles')
                if not isinstance(qos, list):
                    try:
                        qos = yaml.safe_load(ch.metadata.get('offered_qos_profiles', '')) or []
                    except yaml.YAMLError:
                        qos = []
                topics.append(TopicRecord(ch.topic, sch.name if sch else '', cid, qos,
                                          ch.metadata.get('topic_type_hash', ''),
                                          counts.get(cid, 0)))
            old = rosbag2_meta if isinstance(rosbag2_meta, dict) else {}
            meta = bag_metadata(topics, dst.name, t0 or 0, t1, old.get('custom_data') or {},
                                old.get('ros_distro'))
            data = _serialized_metadata(meta)
            data.update(rosbag2_extra)
            w.add_metadata('rosbag2', data)
        w.finish()
    finally:
        out_file.close()
    return {'messages': sum(counts.values()), 'chunks': res.chunks,
            'bad_chunks': res.bad_chunks, 'truncated_bytes': res.truncated_bytes,
            'complete': res.complete, 'error': res.error,
            'topics': {ch.topic: counts.get(cid, 0) for cid, ch in channels.items()}}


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


def export_csv(path: str | os.PathLike, out_dir: str | os.PathLike,
               topics: Iterable[str] | None = None) -> dict[str, Any]:
    """
    Write one CSV per decodable topic into ``out_dir``; report the others.

    Columns: ``log_time_ns, publish_time_ns, log_time_s`` then the flattened fields
    (:func:`flatten_message`) in first-seen order. Returns ``{'files': {topic: path},
    'rows': {topic: n}, 'skipped': {topic: reason}}``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    unknown: dict[str, str] = {}
    rows: dict[str, list[dict[str, Any]]] = {}
    columns: dict[str, dict[str, None]] = {}
    for m in decode_messages(path, topics, unknown):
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
        with open(fn, 'w', newline='', encoding='utf-8') as stream:
            wr = csv.DictWriter(stream, fieldnames=list(columns[topic]), restval='')
            wr.writeheader()
            for row in topic_rows:
                wr.writerow({k: (repr(v) if isinstance(v, float) and not math.isfinite(v)
                                 else v) for k, v in row.items()})
        files[topic] = str(fn)
    return {'files': files, 'rows': {t: len(r) for t, r in rows.items()}, 'skipped': unknown}
