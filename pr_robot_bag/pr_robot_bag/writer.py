"""
Write rosbag2 bags: a bag directory or one MCAP file (:class:`BagWriter`); no ROS import.

A path ending in ``.mcap`` is written as that one file; any other path is a rosbag2 bag
directory, ``<path>/<name>_0.mcap`` + ``<path>/metadata.yaml`` (written at :meth:`finish`, as
rosbag2's ``SequentialWriter`` does; a directory without it, e.g. after a crash, is still read).
An existing file or directory is never overwritten (``FileExistsError``).

A file written by :class:`BagWriter` carries what rosbag2's MCAP storage plugin (Jazzy,
``rosbag2_storage_mcap/src/mcap_storage.cpp``) writes, so ``ros2 bag info/play`` and Foxglove
can open it:

- header profile ``ros2``;
- one schema per type, name ``pkg/msg/Type``, encoding ``ros2msg``, data = the root ``.msg`` text
  followed by every dependency as ``\n`` + 80 ``=`` + ``\nMSG: pkg/Type\n`` + its text
  (:func:`message_definition`, the algorithm of rosbag2's
  ``local_message_definition_source.cpp``);
- one channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles`` (YAML,
  metadata version 9 string policies) and ``topic_type_hash`` (``RIHS01_...``);
- messages with ``log_time`` = receive time, ``publish_time`` = the publisher's timestamp,
  ``sequence`` = 0;
- a ``rosbag2`` metadata record whose ``serialized_metadata`` is the YAML of rosbag2's
  BagMetadata (version 9, ``custom_data`` holds the run's parameters), written at open and again
  at :meth:`BagWriter.finish`;
- zstd chunks with message indexes, a chunk index, Statistics and summary offsets; CRCs of
  every chunk, of the data section (DataEnd) and of the summary, checked on read.

Crash loss is bounded: a chunk is closed and handed to the OS when it holds
:data:`DEFAULT_CHUNK_SIZE` bytes of records or when :data:`DEFAULT_FLUSH_PERIOD_S` of wall time has
passed since the last flush, whichever comes first, and the file is written without a user-space
buffer. A SIGKILL therefore loses at most the open chunk; :func:`recover` rewrites every complete
chunk of such a file into a finished, indexed one.

Times are integer nanoseconds here (the MCAP boundary); topics are ROS names (``/joint_states``).
"""

from __future__ import annotations

import os
from pathlib import Path
import time
from typing import Any, BinaryIO, Callable, Iterable

from mcap.writer import CompressionType, Writer

from pr_robot_bag.definitions import message_definition, topic_type_hash
from pr_robot_bag.metadata import (
    METADATA_FILENAME,
    TopicRecord,
    bag_metadata,
    metadata_yaml,
    qos_profiles_yaml,
    serialized_metadata,
)

#: Bytes of serialized records per chunk (before compression). 64 KiB is about 0.25 s of the
#: suite's 1 kHz joint_states + effort command traffic, so a SIGKILL loses at most that much.
DEFAULT_CHUNK_SIZE = 64 * 1024
#: Wall-clock seconds after which an open chunk is closed even if it is not full, so slow topics
#: (plans, status) are on disk within this time too.
DEFAULT_FLUSH_PERIOD_S = 1.0
LIBRARY = 'pr_robot_bag.writer'
# ----------------------------------------------------------------------------------------------
# Writer
# ----------------------------------------------------------------------------------------------


class UnbufferedFile:
    """
    A write-only file without a user-space buffer, so every finished chunk reaches the OS.

    ``mcap.Writer`` wraps raw files in a ``BufferedWriter``; this object is not a ``RawIOBase``,
    so it is used as is. Writes happen per record batch (a chunk, its indexes), not per message.
    """

    def __init__(self, path: str | os.PathLike, overwrite: bool = False) -> None:
        flags = os.O_WRONLY | os.O_CREAT | (os.O_TRUNC if overwrite else os.O_EXCL)
        try:
            self._fd = os.open(os.fspath(path), flags, 0o644)
        except FileExistsError:
            raise FileExistsError(f'{path} exists; a bag is never overwritten') from None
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


class BagWriter:
    """
    Write one rosbag2-compatible MCAP file (see the module docstring for the records).

    Parameters
    ----------
    path
        Output bag: a ``.mcap`` file, else a bag directory (see the module docstring); parent
        directories are created; neither may exist. Or a binary stream (one MCAP file).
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
        #: the bag directory, or None when writing a single ``.mcap`` file or a stream
        self.directory: Path | None = None
        if hasattr(path, 'write'):  # a binary stream (tests: io.BytesIO); not closed by us
            self.path = Path(getattr(path, 'name', None) or 'stream.mcap')
            self._file = path
            self._owns_file = False
        else:
            target = Path(path)
            if target.exists() or target.is_symlink():
                raise FileExistsError(f'{target} exists; a bag is never overwritten')
            if target.name.endswith('.mcap'):
                self.path = target
                target.parent.mkdir(parents=True, exist_ok=True)
            else:
                target.parent.mkdir(parents=True, exist_ok=True)
                try:
                    target.mkdir()
                except FileExistsError:
                    raise FileExistsError(f'{target} exists; a bag is never overwritten') \
                        from None
                self.directory = target
                self.path = target / f'{target.name}_0.mcap'
            self._file = UnbufferedFile(self.path)
            self._owns_file = True
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.chunk_size = int(chunk_size)
        self.flush_period_s = float(flush_period_s)
        self._search = list(search_prefixes) if search_prefixes is not None else None
        self._monotonic = monotonic
        comp = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                '': CompressionType.NONE, 'none': CompressionType.NONE}[compression]
        self._writer = Writer(self._file, chunk_size=self.chunk_size, compression=comp,
                              enable_data_crcs=True)
        self._writer.start(profile='ros2', library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, TopicRecord] = {}
        self._start_ns: int | None = None
        self._end_ns = 0
        self._pending = 0
        self._last_flush = self._monotonic()
        self._finished = False
        self._writer.add_metadata('rosbag2', serialized_metadata(self._metadata()))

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

    def add_metadata(self, name: str, data: dict[str, Any]) -> None:
        """Write an MCAP metadata record ``name`` (a string map) now."""
        if self._finished:
            raise RuntimeError('writer is finished')
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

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
    def bag_path(self) -> Path:
        """What a reader opens: the bag directory, or the ``.mcap`` file."""
        return self.directory if self.directory is not None else self.path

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
            meta = self._metadata()
            self._writer.add_metadata('rosbag2', serialized_metadata(meta))
            self._writer.finish()
        finally:
            if self._owns_file:
                self._file.close()
        if self.directory is not None:
            write_metadata_file(self.directory, meta)

    close = finish

    @property
    def finished(self) -> bool:
        """True once :meth:`finish` ran."""
        return self._finished

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc: object) -> None:
        self.finish()


def write_metadata_file(directory: str | os.PathLike, meta: dict[str, Any]) -> Path:
    """Write ``<directory>/metadata.yaml`` (via a temporary file, so it is whole or absent)."""
    out = Path(directory) / METADATA_FILENAME
    tmp = out.with_name(f'.{METADATA_FILENAME}.tmp')
    tmp.write_text(metadata_yaml(meta), encoding='utf-8')
    os.replace(tmp, out)
    return out
