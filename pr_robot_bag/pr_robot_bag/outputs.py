"""
Outputs of the bag tools: never onto an input, never over an existing file unless asked, and
never half-written; no ROS import.

Every verb that writes (``bag recover -o``, ``bag export --csv``, ``bag plot -o``) goes through
:func:`check_output` before any work and :func:`atomic_file` / :func:`atomic_dir` to write:

- an output that *is* one of the inputs (the same ``(st_dev, st_ino)``: a hard link, a symlink,
  another spelling of the path) is refused, ``--overwrite`` or not;
- an existing output is refused unless ``overwrite`` (``--overwrite``);
- the output is written to a temporary name beside it and moved into place only when complete:
  without ``overwrite`` with ``os.link`` (fails if the name appeared meanwhile: nothing is
  replaced), with it by ``os.replace``. A crash leaves the old file (or nothing) and a
  ``.*.tmp*`` file, never a truncated output.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
import shutil
import tempfile
from typing import Iterable, Iterator


class OutputError(ValueError):
    """The output cannot be written as asked; ``str()`` is one line for the user."""


class OutputExists(OutputError, FileExistsError):
    """The output exists and ``overwrite`` was not given."""


def file_id(path: str | os.PathLike) -> tuple[int, int] | None:
    """``(st_dev, st_ino)`` of ``path`` (symlinks followed), or None if it does not exist."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino


def _input_ids(inputs: Iterable[str | os.PathLike]) -> dict[tuple[int, int], str]:
    ids = {}
    for p in inputs:
        fid = file_id(p)
        if fid is not None:
            ids[fid] = str(p)
        if os.path.isdir(p):  # a bag directory: every file in it is an input too
            for child in Path(p).iterdir():
                cid = file_id(child)
                if cid is not None:
                    ids.setdefault(cid, str(child))
    return ids


def check_output(out: str | os.PathLike, inputs: Iterable[str | os.PathLike] = (),
                 overwrite: bool = False, directory: bool = False) -> Path:
    """
    Refuse ``out`` if it is one of ``inputs`` (by inode) or exists and ``overwrite`` is False.

    ``directory``: ``out`` is a directory to be created (a bag directory); refused as well if
    any input file lives in it. Returns ``out`` as a Path; raises :class:`OutputError`.
    """
    out = Path(out)
    ids = _input_ids(inputs)
    fid = file_id(out)
    if fid is not None and fid in ids:
        raise OutputError(f'{out} is the input {ids[fid]} (same file); refusing to write '
                          'over the input, --overwrite or not')
    if directory and out.is_dir():
        for child in out.iterdir():
            cid = file_id(child)
            if cid is not None and cid in ids:
                raise OutputError(f'{out} holds the input {ids[cid]}; refusing to replace it')
    if os.path.lexists(out) and not overwrite:
        raise OutputExists(f'{out} exists; not overwritten (give --overwrite to replace it)')
    if os.path.lexists(out) and (out.is_dir() and not out.is_symlink()) != directory:
        raise OutputError(f'{out} exists and is {"not " if directory else ""}a directory')
    return out


def _umask() -> int:
    """This process's umask (read by setting it and back: there is no getter)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _tmp_name(out: Path, suffix: str = '') -> Path:
    fd, name = tempfile.mkstemp(prefix=f'.{out.name}.', suffix=f'.tmp{suffix}',
                                dir=out.parent)
    os.close(fd)
    return Path(name)


@contextlib.contextmanager
def atomic_file(out: str | os.PathLike, overwrite: bool = False,
                keep_suffix: bool = False) -> Iterator[Path]:
    """
    Yield a temporary path beside ``out``; on success move it to ``out`` (see the module
    docstring), on an exception remove it. ``keep_suffix``: the temporary name ends in
    ``out``'s suffix (for writers that pick the format by it, e.g. matplotlib).
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(out, out.suffix if keep_suffix else '')
    try:
        yield tmp
        if tmp.is_file():   # mkstemp makes it 0600: the mode any new file gets (umask)
            os.chmod(tmp, 0o666 & ~_umask())
        _place(tmp, out, overwrite)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()


def _place(tmp: Path, out: Path, overwrite: bool) -> None:
    if overwrite:
        os.replace(tmp, out)
        return
    try:
        os.link(tmp, out)   # fails if out appeared meanwhile: nothing replaced
    except FileExistsError:
        raise OutputExists(f'{out} exists; not overwritten (give --overwrite to replace it)') \
            from None
    except OSError:          # no hard links here (some file systems): check, then rename
        if os.path.lexists(out):
            raise OutputExists(f'{out} exists; not overwritten') from None
        os.rename(tmp, out)


@contextlib.contextmanager
def atomic_dir(out: str | os.PathLike, overwrite: bool = False) -> Iterator[Path]:
    """
    Yield a new temporary directory beside ``out``; on success it becomes ``out`` (an existing
    ``out`` is replaced only if ``overwrite``: moved aside, the new one renamed in, the old one
    removed); on an exception it is removed.
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f'.{out.name}.', suffix='.tmp', dir=out.parent))
    try:
        yield tmp
        if os.path.lexists(out):
            if not overwrite:
                raise OutputExists(f'{out} exists; not overwritten (give --overwrite)')
            old = Path(tempfile.mkdtemp(prefix=f'.{out.name}.', suffix='.old',
                                        dir=out.parent))
            os.rmdir(old)
            os.rename(out, old)
            os.rename(tmp, out)
            if old.is_dir() and not old.is_symlink():
                shutil.rmtree(old, ignore_errors=True)
            else:
                old.unlink()
        else:
            os.rename(tmp, out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
