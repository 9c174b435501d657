"""
Read MCAP files, finished or cut off anywhere: a tolerant record scanner, messages in log-time
order, and decoding from the schema text (mcap-ros2-support); no ROS import.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
import io
import os
import struct
from typing import Any, BinaryIO, Callable, Iterable, Iterator, NamedTuple
import zlib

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

from pr_robot_bag.bag import MCAP_MAGIC, BagError, as_bag

# ----------------------------------------------------------------------------------------------
# Tolerant record scanner (truncated files) and readers
# ----------------------------------------------------------------------------------------------

_RECORD_READERS: dict[int, Any] = {
    Opcode.HEADER: Header, Opcode.FOOTER: Footer, Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel, Opcode.CHUNK: Chunk, Opcode.METADATA: Metadata,
    Opcode.ATTACHMENT: Attachment, Opcode.DATA_END: DataEnd,
}


#: Largest chunk (uncompressed bytes) believed; rosbag2 writes <= 4 MiB, this suite 64 KiB.
MAX_CHUNK_BYTES = 1 << 30
_FOOTER_LEN = 9 + 8 + 8 + 4          # opcode + length + summary_start + offset_start + crc
_DATA_END_LEN = 9 + 4


class CorruptBag(BagError):
    """A record of the file fails its CRC or its structure; ``str()`` is one line."""


@dataclass
class ScanResult:
    """Counters filled while :func:`scan_records` walks a file."""

    complete: bool = False        # reached the footer
    chunks: int = 0               # complete chunks read
    bad_chunks: int = 0           # chunks whose data failed to decompress or check
    truncated_bytes: int = 0      # bytes after the last complete record
    end_offset: int = 0           # offset just after the last complete record
    error: str = ''
    finished_file: bool = False   # the file ends in the MCAP magic (was finished)
    corrupt: list = None          # one line per corrupt part (bad chunk, CRC, structure)

    def __post_init__(self) -> None:
        if self.corrupt is None:
            self.corrupt = []

    def note(self, what: str) -> None:
        """Record one corrupt part (the first one is also ``error``)."""
        self.corrupt.append(what)
        self.error = self.error or what


def chunk_data(chunk: Chunk, where: str = '') -> bytes:
    """
    The decompressed records of ``chunk``, checked: sizes within bounds (nothing allocated
    beyond :data:`MAX_CHUNK_BYTES` or what the chunk claims), the CRC when the writer stored
    one. Anything wrong raises :class:`CorruptBag` (one line naming ``where``).
    """
    size = int(chunk.uncompressed_size)
    at = f' at {where}' if where else ''
    if size > MAX_CHUNK_BYTES:
        raise CorruptBag(f'corrupt chunk{at}: claims {size} bytes uncompressed')
    try:
        if chunk.compression == 'zstd':
            import zstandard

            claimed = zstandard.frame_content_size(chunk.data)
            if claimed not in (-1, size):
                raise CorruptBag(f'corrupt chunk{at}: zstd frame of {claimed} bytes, chunk '
                                 f'says {size}')
            data = zstandard.ZstdDecompressor().decompress(chunk.data, max_output_size=size)
        elif chunk.compression == 'lz4':
            import lz4.frame

            data = lz4.frame.LZ4FrameDecompressor().decompress(chunk.data, max_length=size)
        elif chunk.compression == '':
            data = chunk.data
        else:
            raise CorruptBag(f'chunk{at}: unsupported compression {chunk.compression!r}')
    except CorruptBag:
        raise
    except Exception as exc:  # zstandard.ZstdError, lz4's RuntimeError, ...
        raise CorruptBag(f'corrupt chunk{at}: {chunk.compression} data does not decompress '
                         f'({_one_line(exc)})') from None
    if len(data) != size:
        raise CorruptBag(f'corrupt chunk{at}: {len(data)} bytes decompressed, chunk says {size}')
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise CorruptBag(f'corrupt chunk{at}: CRC mismatch')
    return data


def _one_line(exc: BaseException) -> str:
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text[:200]


def chunk_records(data: bytes, where: str = '') -> Iterator[tuple[int, int, int]]:
    """``(opcode, body start, body end)`` of each record in a chunk's data, bounds checked."""
    pos, end = 0, len(data)
    while pos < end:
        if pos + 9 > end:
            raise CorruptBag(f'corrupt chunk at {where}: record header cut at {pos}')
        op = data[pos]
        rec_len = int.from_bytes(data[pos + 1:pos + 9], 'little')
        body = pos + 9
        if rec_len > end - body:
            raise CorruptBag(f'corrupt chunk at {where}: record of {rec_len} bytes at {pos} '
                             f'overruns the chunk ({end} bytes)')
        yield op, body, body + rec_len
        pos = body + rec_len


def _parse(opcode: int, body: bytes) -> Any:
    rds = ReadDataStream(io.BytesIO(body))
    if opcode == Opcode.MESSAGE:
        return Message.read(rds, len(body))
    return _RECORD_READERS[opcode].read(rds)


def _chunk_inner(chunk: Chunk, where: str) -> list[Any]:
    data = chunk_data(chunk, where)
    out = []
    for op, a, b in chunk_records(data, where):
        if op in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
            try:
                out.append(_parse(op, data[a:b]))
            except Exception as exc:
                raise CorruptBag(f'corrupt chunk at {where}: malformed record (opcode {op}): '
                                 f'{_one_line(exc)}') from None
    return out


def _file_size(stream: BinaryIO) -> int | None:
    try:
        return os.fstat(stream.fileno()).st_size
    except (AttributeError, OSError, io.UnsupportedOperation):
        return None


def _ends_in_magic(stream: BinaryIO, size: int | None) -> bool:
    if size is None or size < 2 * len(MCAP_MAGIC):
        return False
    pos = stream.tell()
    stream.seek(size - len(MCAP_MAGIC))
    tail = stream.read(len(MCAP_MAGIC))
    stream.seek(pos)
    return tail == MCAP_MAGIC


def scan_records(stream: BinaryIO, result: ScanResult | None = None) -> Iterator[Any]:
    """
    Yield MCAP records in file order, tolerating a file cut off anywhere.

    Walks opcode + length prefixes; a record whose bytes are not all there ends the walk (the
    rest counts as ``truncated_bytes``; no length is believed beyond the file's size). Chunks
    are checked (:func:`chunk_data`: sizes, decompression, CRC when present) and broken up into
    their schema/channel/message records; a corrupt chunk is skipped, counted and noted in
    ``result.corrupt``, as is a data-section CRC mismatch (when the writer stored one) and a
    finished file (one ending in the magic) whose walk stops before its footer. Index and
    summary records are not yielded (schemas/channels repeated in the summary are). This is
    the salvage walk: readers that must not skip (:func:`read_messages`) raise
    :class:`CorruptBag` when ``result.corrupt`` is not empty.
    """
    res = result if result is not None else ScanResult()
    size = _file_size(stream)
    res.finished_file = _ends_in_magic(stream, size)
    magic = stream.read(len(MCAP_MAGIC))
    if magic != MCAP_MAGIC:
        res.error = 'not an MCAP file (bad magic)'
        raise ValueError(res.error)
    offset = len(MCAP_MAGIC)
    res.end_offset = offset
    crc = zlib.crc32(magic)
    while True:
        head = stream.read(9)
        if len(head) < 9:
            res.truncated_bytes = len(head)
            break
        opcode, length = struct.unpack('<BQ', head)
        left = (size - offset - 9) if size is not None else (1 << 40)
        body = stream.read(length) if length <= left else b''
        if len(body) < length:
            res.truncated_bytes = 9 + len(body) if length <= left else max(0, size - offset)
            break
        start = offset
        offset += 9 + length
        res.end_offset = offset
        if opcode == Opcode.DATA_END:
            try:
                (want,) = struct.unpack('<I', body[:4])
            except struct.error:
                want = 0
            if want and want != crc:
                res.note(f'data section CRC mismatch (DataEnd at {start})')
        else:
            crc = zlib.crc32(body, zlib.crc32(head, crc))
        cls = _RECORD_READERS.get(opcode)
        if cls is None and opcode != Opcode.MESSAGE:
            continue
        try:
            rec = _parse(opcode, body)
        except Exception as exc:  # a malformed record ends the useful part of the file
            res.note(f'malformed record (opcode {opcode}) at {start}: {_one_line(exc)}')
            break
        if isinstance(rec, Chunk):
            try:
                inner = _chunk_inner(rec, f'offset {start}')
            except CorruptBag as exc:  # bad compression data, CRC or structure: this chunk
                res.bad_chunks += 1
                res.note(str(exc))
                continue
            res.chunks += 1
            yield from inner
        elif isinstance(rec, Footer):
            res.complete = True
            yield rec
            break
        else:
            yield rec
    if res.finished_file and not res.complete and not res.corrupt:
        res.note(f'damaged file: a finished MCAP file, but its records end at offset '
                 f'{res.end_offset} of {size}')


class BagMessage(NamedTuple):
    """One recorded message: ROS topic, type, times in ns and the CDR bytes."""

    topic: str
    type: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


def open_indexed(f: BinaryIO):
    """
    Return ``(reader, summary)`` if ``f`` is a finished, indexed MCAP, else ``(None, None)``
    (a file cut short or without a summary: callers scan it with :func:`scan_records`).

    A finished file's footer and summary are checked before mcap reads them: the footer's
    offsets within the file, the summary CRC when the writer stored one, every summary
    record's length within the summary; a failure raises :class:`CorruptBag`.
    """
    size = _file_size(f)
    if not _ends_in_magic(f, size) or size < len(MCAP_MAGIC) * 2 + _FOOTER_LEN:
        f.seek(0)
        return None, None
    footer_at = size - len(MCAP_MAGIC) - _FOOTER_LEN
    f.seek(footer_at)
    op, length, summary_start, offsets_start, summary_crc = struct.unpack(
        '<BQQQI', f.read(_FOOTER_LEN))
    if op != Opcode.FOOTER or length != _FOOTER_LEN - 9:
        raise CorruptBag(f'damaged file: no footer record before the closing magic of {size} '
                         'bytes')
    if summary_start == 0:
        f.seek(0)
        return None, None  # finished but unindexed: scanned
    if not len(MCAP_MAGIC) <= summary_start <= footer_at or (
            offsets_start and not summary_start <= offsets_start <= footer_at):
        raise CorruptBag(f'damaged footer: summary offset {summary_start} outside the file '
                         f'({size} bytes)')
    f.seek(summary_start)
    summary = f.read(footer_at - summary_start)
    if summary_crc:
        got = zlib.crc32(struct.pack('<BQQQ', op, length, summary_start, offsets_start),
                         zlib.crc32(summary))
        if got != summary_crc:
            raise CorruptBag('damaged summary: CRC mismatch')
    pos = 0
    while pos < len(summary):
        if pos + 9 > len(summary):
            raise CorruptBag(f'damaged summary: record header cut at {summary_start + pos}')
        rec_len = int.from_bytes(summary[pos + 1:pos + 9], 'little')
        if rec_len > len(summary) - pos - 9:
            raise CorruptBag(f'damaged summary: record of {rec_len} bytes at '
                             f'{summary_start + pos} overruns it')
        pos += 9 + rec_len
    f.seek(0)
    try:
        reader = make_reader(f)
        got = reader.get_summary()
    except Exception as exc:
        raise CorruptBag(f'damaged summary: {_one_line(exc)}') from None
    if got is None:
        f.seek(0)
        return None, None
    return reader, got


def check_data_crc(f: BinaryIO, summary_start: int | None = None) -> None:
    """
    Check the data-section CRC of a finished file (its DataEnd record) when the writer stored
    one (non-zero); raise :class:`CorruptBag` on a mismatch. Reads the whole data section.
    """
    size = _file_size(f)
    if summary_start is None:
        if size is None or size < len(MCAP_MAGIC) * 2 + _FOOTER_LEN:
            return
        f.seek(size - len(MCAP_MAGIC) - _FOOTER_LEN + 9)
        summary_start = struct.unpack('<Q', f.read(8))[0]
    at = summary_start - _DATA_END_LEN
    if summary_start == 0 or at < len(MCAP_MAGIC):
        return
    f.seek(at)
    op, length, want = struct.unpack('<BQI', f.read(_DATA_END_LEN))
    if op != Opcode.DATA_END or length != 4 or want == 0:
        return
    f.seek(0)
    crc, left = 0, at
    while left > 0:
        block = f.read(min(left, 1 << 20))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        left -= len(block)
    if crc != want:
        raise CorruptBag('damaged data section: CRC mismatch (DataEnd)')


def verify_chunks(f: BinaryIO, summary: Any) -> int:
    """
    Check every chunk of an indexed file (:func:`chunk_data`: sizes, decompression, CRC; the
    record structure, :func:`chunk_records`, of chunks without a CRC) and the data-section CRC;
    raise :class:`CorruptBag` at the first bad one. Returns the chunk count.
    """
    n = 0
    size = _file_size(f)
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        where = f'offset {ci.chunk_start_offset}'
        chunk = _read_chunk(f, ci.chunk_start_offset, size, where)
        data = chunk_data(chunk, where)
        if not chunk.uncompressed_crc:   # no CRC (rosbag2's default): check the structure
            for _ in chunk_records(data, where):
                pass
        n += 1
    check_data_crc(f)
    return n


def _read_chunk(f: BinaryIO, offset: int, size: int | None, where: str) -> Chunk:
    if size is not None and offset + 9 > size:
        raise CorruptBag(f'chunk index points past the end of the file ({where})')
    f.seek(offset)
    opcode, length = struct.unpack('<BQ', f.read(9))
    if opcode != Opcode.CHUNK:
        raise CorruptBag(f'no chunk at {where}')
    if size is not None and length > size - offset - 9:
        raise CorruptBag(f'corrupt chunk at {where}: {length} bytes overrun the file')
    try:
        return Chunk.read(ReadDataStream(io.BytesIO(f.read(length))))
    except Exception as exc:
        raise CorruptBag(f'corrupt chunk at {where}: {_one_line(exc)}') from None


@contextlib.contextmanager
def damaged_as_error(path: Any) -> Iterator[None]:
    """
    Turn any error that parsing ``path`` raises (mcap's, ``UnicodeDecodeError``,
    ``struct.error``, ...) into :class:`CorruptBag` naming the file: bytes of the file decide
    what fails, so every failure is a damaged file, said in one line. OS errors pass.
    """
    try:
        yield
    except CorruptBag as exc:
        text = str(exc)
        raise CorruptBag(text if text.startswith(str(path)) else f'{path}: {text}') from None
    except (BagError, OSError):
        raise
    except Exception as exc:
        raise CorruptBag(f'{path}: damaged file ({type(exc).__name__}: {_one_line(exc)})') \
            from None


def _checked_scan(f: BinaryIO, path: Any, result: ScanResult | None = None) -> Iterator[Any]:
    """:func:`scan_records`, raising :class:`CorruptBag` at the end if anything was corrupt."""
    res = result if result is not None else ScanResult()
    yield from scan_records(f, res)
    if res.corrupt:
        more = f' (and {len(res.corrupt) - 1} more)' if len(res.corrupt) > 1 else ''
        raise CorruptBag(f'{path}: {res.corrupt[0]}{more}; `pr-robot bag recover` salvages '
                         'the intact chunks')


def _scan_messages(f: BinaryIO, topics: set[str] | None,
                   result: ScanResult | None = None) -> list[BagMessage]:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    out: list[BagMessage] = []
    for rec in _checked_scan(f, getattr(f, 'name', ''), result):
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
    with damaged_as_error(path):
        return _file_messages_of(path, wanted, progress)


def _file_messages_of(path: str | os.PathLike, wanted: set[str] | None,
                      progress: Callable[[int], None]) -> list[BagMessage]:
    with open(path, 'rb') as f:
        try:
            reader, summary = open_indexed(f)
        except CorruptBag as exc:
            raise CorruptBag(f'{path}: {exc}') from None
        if reader is None:
            return _scan_messages(f, wanted)
        try:
            if summary.chunk_indexes:
                msgs = list(_indexed_chunk_messages(f, summary, wanted, progress))
                check_data_crc(f)
                return msgs
            check_data_crc(f)
        except CorruptBag as exc:
            raise CorruptBag(f'{path}: {exc}; `pr-robot bag recover` salvages the intact '
                             'chunks') from None
        # unchunked file: walked record by record, every length checked
        f.seek(0)
        return _scan_messages(f, wanted)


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
    size = _file_size(f)
    for ci in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
        if ci.message_index_offsets and not (set(ci.message_index_offsets) & set(chans)):
            continue  # indexed and none of the wanted channels in it
        if progress is not None:
            progress(ci.chunk_start_offset)
        where = f'offset {ci.chunk_start_offset}'
        data = chunk_data(_read_chunk(f, ci.chunk_start_offset, size, where), where)
        view = memoryview(data)
        for op, body, end in chunk_records(data, where):
            if op != msg_op:
                continue
            if end - body < _MESSAGE_HEAD.size:
                raise CorruptBag(f'corrupt chunk at {where}: message record of '
                                 f'{end - body} bytes')
            cid, _, log_t, pub_t = _MESSAGE_HEAD.unpack_from(data, body)
            ch = chans.get(cid)
            if ch is not None:
                yield BagMessage(ch.topic, types[cid], log_t, pub_t,
                                 bytes(view[body + _MESSAGE_HEAD.size:end]))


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
        with damaged_as_error(path), open(path, 'rb') as f:
            reader, summary = open_indexed(f)
            if summary is not None:
                for ch in summary.channels.values():
                    out.setdefault(ch.topic, (summary.schemas.get(ch.schema_id),
                                              ch.message_encoding))
                continue
            schemas: dict[int, Schema] = {}
            for rec in _checked_scan(f, path):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    out.setdefault(rec.topic, (schemas.get(rec.schema_id), rec.message_encoding))
    return out
