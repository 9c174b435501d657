"""
A bag as the user names it, resolved to the MCAP files to read; no ROS import.

``open_bag`` accepts what ``ros2 bag`` accepts and a little more:

- a rosbag2 bag directory (``metadata.yaml`` + ``<name>_<i>.mcap``; without ``metadata.yaml``,
  e.g. after a crash, every ``*.mcap`` in it in split order), or its ``metadata.yaml``;
- one MCAP file, or several (the files of a split bag, read in the order given);
- file-compressed bags (``compression_mode: FILE``, ``*.mcap.zstd``): decompressed to a
  temporary file that is removed at exit;
- sqlite3 bags (``*.db3`` with their metadata.yaml): read with Python's ``sqlite3`` and
  converted to a temporary MCAP file.

Everything that can be wrong with the input raises :class:`BagError` with one line to show.
"""

from __future__ import annotations

import atexit
from dataclasses import dataclass, field
import os
from pathlib import Path
import re
import shutil
import tempfile
from typing import Any, Iterable, Sequence

from pr_robot_bag.metadata import METADATA_FILENAME, parse_qos_profiles, read_metadata_yaml

MCAP_MAGIC = b'\x89MCAP0\r\n'
SQLITE_MAGIC = b'SQLite format 3\x00'
ZSTD_MAGIC = b'\x28\xb5\x2f\xfd'
_SPLIT_INDEX = re.compile(r'_(\d+)\.(?:mcap|db3)(?:\.zstd)?$')


class BagError(ValueError):
    """The input is not a readable bag; ``str()`` is one line for the user."""


@dataclass
class Bag:
    """
    A resolved bag.

    ``files`` are the storage files in order as named on disk; :meth:`mcap_files` are readable
    MCAP files (``files`` themselves, or temporary decompressed / converted copies).
    """

    path: Path
    files: list[Path]
    storage_id: str = 'mcap'
    directory: Path | None = None
    metadata: dict[str, Any] | None = None  # metadata.yaml's rosbag2_bagfile_information
    compression_format: str = ''
    compression_mode: str = ''
    _mcap: list[Path] | None = field(default=None, repr=False)

    @property
    def name(self) -> str:
        """Bag name for titles: the directory's or the single file's name."""
        return (self.directory or self.path).name

    @property
    def size_bytes(self) -> int:
        """Bytes on disk of the storage files (and metadata.yaml, as ``ros2 bag info``)."""
        total = sum(f.stat().st_size for f in self.files)
        if self.directory is not None and (self.directory / METADATA_FILENAME).is_file():
            total += (self.directory / METADATA_FILENAME).stat().st_size
        return total

    def mcap_files(self) -> list[Path]:
        """Readable MCAP files in order; decompresses or converts on first use."""
        if self._mcap is None:
            if self.storage_id == 'sqlite3':
                self._mcap = [_convert_sqlite3(self)]
            else:
                self._mcap = [_decompress_file(f) if f.name.endswith('.zstd') else f
                              for f in self.files]
        return self._mcap


def _split_key(p: Path) -> tuple[int, str]:
    m = _SPLIT_INDEX.search(p.name)
    return (int(m.group(1)) if m else -1, p.name)


def _sniff(path: Path) -> str:
    try:
        with open(path, 'rb') as f:
            head = f.read(16)
    except OSError as exc:
        raise BagError(f'cannot read {path}: {exc.strerror}') from None
    if head.startswith(MCAP_MAGIC):
        return 'mcap'
    if head.startswith(SQLITE_MAGIC):
        return 'sqlite3'
    if head.startswith(ZSTD_MAGIC):
        return 'zstd'
    return ''


def open_bag(paths: str | os.PathLike | Sequence[str | os.PathLike]) -> Bag:
    """Resolve a bag directory, its metadata.yaml, one storage file or a split bag's files."""
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = [Path(p) for p in paths]
    if not paths:
        raise BagError('no bag given')
    if len(paths) > 1:
        for p in paths:
            if p.is_dir():
                raise BagError(f'{p} is a directory: give one bag directory, or the files of '
                               'one split bag')
        bags = [open_bag(p) for p in paths]
        kinds = {b.storage_id for b in bags}
        if kinds != {'mcap'}:
            raise BagError('several files are read as one split bag only when all are MCAP')
        return Bag(paths[0], [f for b in bags for f in b.files], 'mcap',
                   _mcap=[f for b in bags for f in b.mcap_files()])
    path = paths[0]
    if not path.exists():
        raise BagError(f'no such file or directory: {path}')
    if path.is_file() and path.name == METADATA_FILENAME:
        path = path.parent
    if path.is_dir():
        return _open_directory(path)
    kind = _sniff(path)
    if kind == 'mcap':
        return Bag(path, [path])
    if kind == 'zstd':
        if path.name.endswith('.mcap.zstd') or path.name.endswith('.zstd'):
            if path.name.endswith('.db3.zstd'):
                raise BagError(f'{path}: zstd-compressed sqlite3 files are not supported')
            return Bag(path, [path], compression_format='zstd', compression_mode='FILE')
        raise BagError(f'not a bag: {path} (zstd data, but not named *.mcap.zstd)')
    if kind == 'sqlite3':
        if (path.parent / METADATA_FILENAME).is_file():
            return _open_directory(path.parent)
        raise BagError(f'{path}: a sqlite3 file is read only with its bag directory '
                       f'(metadata.yaml beside it)')
    raise BagError(f'not a bag: {path} (neither MCAP, sqlite3 nor zstd data)')


def _open_directory(path: Path) -> Bag:
    meta_path = path / METADATA_FILENAME
    meta = None
    if meta_path.is_file():
        try:
            meta = read_metadata_yaml(meta_path)
        except ValueError as exc:
            raise BagError(str(exc)) from None
    if meta is not None:
        storage = str(meta.get('storage_identifier') or '')
        mode = str(meta.get('compression_mode') or '')
        fmt = str(meta.get('compression_format') or '')
        if mode.upper() == 'MESSAGE':
            raise BagError(f'{path}: message-compressed bags ({fmt}) are not supported; '
                           '`ros2 bag convert` them to an uncompressed or file-compressed bag')
        if mode.upper() == 'FILE' and fmt.lower() != 'zstd':
            raise BagError(f'{path}: file compression {fmt!r} is not supported (only zstd)')
        rel = meta.get('relative_file_paths') or [f.get('path') for f in meta.get('files') or []
                                                  if isinstance(f, dict)]
        files = []
        for r in rel:
            f = path / str(r)
            if not f.is_file() and (path / Path(str(r)).name).is_file():
                f = path / Path(str(r)).name  # paths recorded as <bag>/<file> (older rosbag2)
            if not f.is_file():
                raise BagError(f'{path}: {r} is listed in {METADATA_FILENAME} but missing')
            files.append(f)
        if not files:
            files = _storage_files(path)
        if not storage:
            storage = 'sqlite3' if files and files[0].name.endswith('.db3') else 'mcap'
        if storage not in ('mcap', 'sqlite3'):
            raise BagError(f'{path}: storage {storage!r} is not supported (mcap, sqlite3)')
        bag = Bag(path, files, storage, path, meta, fmt, mode)
    else:
        files = _storage_files(path)
        storage = 'sqlite3' if files[0].name.endswith('.db3') else 'mcap'
        if storage == 'sqlite3':
            raise BagError(f'{path}: a sqlite3 bag without {METADATA_FILENAME} cannot be read')
        bag = Bag(path, files, storage, path,
                  compression_format='zstd' if files[0].name.endswith('.zstd') else '',
                  compression_mode='FILE' if files[0].name.endswith('.zstd') else '')
    if bag.storage_id == 'mcap':
        for f in bag.files:
            kind = _sniff(f)
            if kind not in ('mcap', 'zstd'):
                raise BagError(f'not an MCAP file: {f}')
    return bag


def _storage_files(path: Path) -> list[Path]:
    for pattern in ('*.mcap', '*.mcap.zstd', '*.db3'):
        files = sorted((f for f in path.glob(pattern) if f.is_file()), key=_split_key)
        if files:
            return files
    raise BagError(f'{path}: no bag files in this directory (*.mcap, *.mcap.zstd, *.db3)')


# ----------------------------------------------------------------------------------------------
# Temporary copies
# ----------------------------------------------------------------------------------------------

_TMP: list[str] = []


def _tmpdir() -> Path:
    if not _TMP:
        _TMP.append(tempfile.mkdtemp(prefix='pr_robot_bag_'))
        atexit.register(shutil.rmtree, _TMP[0], True)
    return Path(_TMP[0])


def _decompress_file(path: Path) -> Path:
    import zstandard

    out = _tmpdir() / f'{len(list(_tmpdir().iterdir()))}_{path.name[:-len(".zstd")]}'
    try:
        with open(path, 'rb') as src, open(out, 'wb') as dst:
            zstandard.ZstdDecompressor().copy_stream(src, dst)
    except (OSError, zstandard.ZstdError) as exc:
        raise BagError(f'cannot decompress {path}: {exc}') from None
    if _sniff(out) != 'mcap':
        raise BagError(f'{path} does not hold an MCAP file')
    return out


def _convert_sqlite3(bag: Bag) -> Path:
    """
    Copy a sqlite3 bag into a temporary MCAP file (the readers only read MCAP).

    Read with Python's own ``sqlite3``: rosbag2's ``topics`` table (id, name, type,
    serialization_format, offered_qos_profiles[, type_description_hash]), ``messages``
    (topic_id, timestamp, data) and, from metadata version 8 on, ``message_definitions``; the
    schema text is the bag's when it has one, else the installed definition.
    """
    import sqlite3

    from pr_robot_bag.definitions import message_definition
    from pr_robot_bag.writer import BagWriter

    out = _tmpdir() / f'{len(list(_tmpdir().iterdir()))}_{bag.name}.mcap'
    custom = (bag.metadata or {}).get('custom_data') or {}
    try:
        with BagWriter(out, custom_data=custom) as writer:
            for db_path in bag.files:
                _copy_sqlite3(sqlite3.connect(f'file:{db_path}?mode=ro', uri=True), db_path,
                              writer, message_definition)
    except sqlite3.Error as exc:
        raise BagError(f'cannot read sqlite3 bag {bag.path}: {exc}') from None
    return out


def _copy_sqlite3(db: Any, db_path: Path, writer: Any, message_definition: Any) -> None:
    try:
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not {'topics', 'messages'} <= tables:
            raise BagError(f'{db_path}: not a rosbag2 sqlite3 file (no topics/messages tables)')
        defs = {}
        if 'message_definitions' in tables:
            for type_name, enc, text in db.execute(
                    'SELECT topic_type, encoding, encoded_message_definition '
                    'FROM message_definitions'):
                if text:
                    defs[type_name] = (enc, text)
        cols = [r[1] for r in db.execute('PRAGMA table_info(topics)')]
        names = {}
        for row in db.execute(f'SELECT {", ".join(cols)} FROM topics'):
            t = dict(zip(cols, row))
            type_name = str(t['type'])
            if str(t['name']) not in writer.topics:
                writer.add_topic(str(t['name']), type_name,
                                 parse_qos_profiles(t.get('offered_qos_profiles') or ''),
                                 definition=defs.get(type_name) or message_definition(type_name),
                                 type_hash=t.get('type_description_hash') or None)
            names[t['id']] = str(t['name'])
        for topic_id, stamp, data in db.execute(
                'SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp'):
            if topic_id in names:
                writer.write(names[topic_id], bytes(data), int(stamp))
    finally:
        db.close()


def as_bag(bag: Bag | str | os.PathLike | Iterable[str | os.PathLike]) -> Bag:
    """``bag`` itself, or :func:`open_bag` of it."""
    return bag if isinstance(bag, Bag) else open_bag(bag if isinstance(bag, (str, os.PathLike))
                                                     else list(bag))
