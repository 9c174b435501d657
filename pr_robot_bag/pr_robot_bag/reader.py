"""
Read MCAP files, finished or cut off anywhere: a tolerant record scanner, messages in log-time
order, and decoding from the schema text (mcap-ros2-support); no ROS import.
"""

from __future__ import annotations

from dataclasses import dataclass
import io
import os
import struct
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
    Metadata,
    Schema,
)
from mcap.stream_reader import breakup_chunk

from pr_robot_bag.bag import MCAP_MAGIC, as_bag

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


def open_indexed(f: BinaryIO):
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


def read_messages(bag: Any, topics: Iterable[str] | None = None,
                  progress: Callable[[int, int], None] | None = None) -> Iterator[BagMessage]:
    """
    Yield :class:`BagMessage` of a bag (:func:`pr_robot_bag.bag.open_bag`: directory, file,
    split files) in log-time order (ties in file order, files in bag order).

    Finished files are read through their indexes (only chunks holding wanted topics); a
    truncated or unindexed file is scanned with :func:`scan_records` (everything in complete
    chunks). Either way the messages are read in file order and stably sorted in memory:
    mcap's own log-time-order heap costs ~5x more for files that are already (nearly) in
    order, as recorded files are; memory is about the uncompressed size of the selection.
    ``progress(done, total)`` is called as the files are read (bytes of the files).
    """
    wanted = set(topics) if topics is not None else None
    files = as_bag(bag).mcap_files()
    sizes = [os.path.getsize(f) for f in files]
    out: list[BagMessage] = []
    for k, path in enumerate(files):
        base = sum(sizes[:k])

        def step(done: int, base: int = base) -> None:
            if progress is not None:
                progress(base + done, sum(sizes))

        out.extend(_file_messages(path, wanted, step))
        step(sizes[k])
    out.sort(key=lambda m: m.log_time_ns)  # stable: ties keep file order
    yield from out


def _file_messages(path: str | os.PathLike, wanted: set[str] | None,
                   progress: Callable[[int], None]) -> list[BagMessage]:
    with open(path, 'rb') as f:
        reader, summary = open_indexed(f)
        if reader is None:
            return _scan_messages(f, wanted)
        if summary.chunk_indexes:
            return list(_indexed_chunk_messages(f, summary, wanted, progress))
        # unchunked file: mcap's reader walks it
        return [BagMessage(ch.topic, sch.name if sch else '', msg.log_time, msg.publish_time,
                           msg.data)
                for sch, ch, msg in reader.iter_messages(
                    topics=sorted(wanted) if wanted is not None else None,
                    log_time_order=False)]


_MESSAGE_HEAD = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time


def _indexed_chunk_messages(f: BinaryIO, summary: Any, wanted: set[str] | None,
                            progress: Callable[[int], None] | None = None
                            ) -> Iterator[BagMessage]:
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
        if progress is not None:
            progress(ci.chunk_start_offset)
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


def decode_messages(bag: Any, topics: Iterable[str] | None = None,
                    unknown: dict[str, str] | None = None,
                    decoder_for: Callable[[str], Callable[[bytes], Any] | None] | None = None,
                    progress: Callable[[int, int], None] | None = None
                    ) -> Iterator[DecodedMessage]:
    """
    Yield decoded messages of a bag in log-time order; topics that cannot be decoded are skipped.

    Each skipped topic is put in ``unknown`` as ``{topic: reason}`` (no schema, an encoding
    other than ``ros2msg``, or a definition mcap-ros2-support cannot parse) instead of raising.
    Service-event channels (schema = the ``.srv`` text, as rosbag2 writes them) are decoded as
    their event message (:func:`pr_robot_bag.definitions.service_event_definition`).
    ``decoder_for(type_name)`` may supply a faster decoder (e.g. rclpy's C deserialiser, about
    10x faster); when it returns None the schema-text decoder of mcap-ros2-support is used.
    """
    bag = as_bag(bag)
    unknown = unknown if unknown is not None else {}
    decoders: dict[str, Callable[[bytes], Any] | None] = {}
    schemas = schemas_by_topic(bag)
    for m in read_messages(bag, topics, progress):
        if m.topic not in decoders:
            sch, enc = schemas.get(m.topic, (None, ''))
            decoders[m.topic] = _decoder(m.topic, m.type, sch, enc, decoder_for, unknown)
        dec = decoders[m.topic]
        if dec is None:
            continue
        try:
            obj = dec(m.data)
        except Exception as exc:
            unknown.setdefault(m.topic, f'type {m.type}: decode failed ({exc})')
            continue
        yield DecodedMessage(m.topic, m.type, m.log_time_ns, m.publish_time_ns, obj)


def _decoder(topic: str, type_name: str, sch: Schema | None, enc: str,
             decoder_for: Callable[[str], Callable[[bytes], Any] | None] | None,
             unknown: dict[str, str]) -> Callable[[bytes], Any] | None:
    import contextlib

    from mcap_ros2.decoder import DecoderFactory

    from pr_robot_bag.definitions import is_service_event, service_event_definition

    try:
        if decoder_for is not None and type_name:
            dec = decoder_for(type_name)
            if dec is not None:
                return dec
        if (sch is not None and sch.encoding == 'ros2msg' and is_service_event(topic, sch.name)
                and b'---' in sch.data):
            name, text = service_event_definition(sch.name, sch.data.decode('utf-8'))
            sch = Schema(id=sch.id, name=name, encoding='ros2msg', data=text.encode('utf-8'))
        # the vendored rosidl parser prints 'Error with: ...' on stderr before it raises
        with contextlib.redirect_stderr(io.StringIO()):
            dec = DecoderFactory().decoder_for(enc or 'cdr', sch)
        if dec is None:
            unknown[topic] = (f'type {type_name or "?"}: no ros2msg schema '
                              f'(encoding {sch.encoding if sch else "none"!r})')
        return dec
    except Exception as exc:
        unknown[topic] = f'type {type_name}: cannot parse definition ({exc})'
        return None


def schemas_by_topic(bag: Any) -> dict[str, tuple[Schema | None, str]]:
    """``{topic: (schema, message encoding)}`` of every file of a bag (first file wins)."""
    out: dict[str, tuple[Schema | None, str]] = {}
    for path in as_bag(bag).mcap_files():
        with open(path, 'rb') as f:
            reader, summary = open_indexed(f)
            if summary is not None:
                for ch in summary.channels.values():
                    out.setdefault(ch.topic, (summary.schemas.get(ch.schema_id),
                                              ch.message_encoding))
                continue
            schemas: dict[int, Schema] = {}
            for rec in scan_records(f):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    out.setdefault(rec.topic, (schemas.get(rec.schema_id), rec.message_encoding))
    return out
